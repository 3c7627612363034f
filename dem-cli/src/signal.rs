//! Interrupts: Ctrl-C (SIGINT), and SIGTERM and SIGHUP (what batch schedulers such as
//! Slurm and PBS send before a kill, and what a closed terminal sends) alike. The first
//! asks the running stage to write a checkpoint and stop, after which the process exits
//! with [`EXIT_INTERRUPTED`]; a second ends the process at once, with the same code.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

/// Exit status of a run stopped by an interrupt (SIGINT, SIGTERM or SIGHUP) after its
/// checkpoint was written: 128 + SIGINT, the shell's code for Ctrl-C, whichever of the
/// three came (the handler is not told which).
pub const EXIT_INTERRUPTED: u8 = 130;

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static PRESSES: AtomicU32 = AtomicU32::new(0);

/// Installs the handler of SIGINT, SIGTERM and SIGHUP (once per process; later calls
/// do nothing).
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        let n = PRESSES.fetch_add(1, Ordering::SeqCst);
        INTERRUPTED.store(true, Ordering::SeqCst);
        if n == 0 {
            eprintln!(
                "\ninterrupt (Ctrl-C, SIGTERM or SIGHUP): writing a checkpoint and stopping (interrupt again to quit now, without one)"
            );
        } else {
            eprintln!("\nsecond interrupt: quitting without a checkpoint");
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
    });
}

/// Whether an interrupt came.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// The flag the first interrupt raises, for the study's runner to stop at.
pub fn flag() -> &'static AtomicBool {
    &INTERRUPTED
}
