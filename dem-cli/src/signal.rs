//! Ctrl-C: the first press asks the running stage to write a checkpoint and stop; a
//! second press ends the process at once.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static PRESSES: AtomicU32 = AtomicU32::new(0);

/// Installs the Ctrl-C handler (once per process; later calls do nothing).
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        let n = PRESSES.fetch_add(1, Ordering::SeqCst);
        INTERRUPTED.store(true, Ordering::SeqCst);
        if n == 0 {
            eprintln!(
                "\ninterrupt: writing a checkpoint and stopping (press Ctrl-C again to quit now)"
            );
        } else {
            eprintln!("\nsecond interrupt: quitting without a checkpoint");
            std::process::exit(130);
        }
    });
}

/// Whether Ctrl-C was pressed.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// The flag the first Ctrl-C raises, for the study's runner to stop at.
pub fn flag() -> &'static AtomicBool {
    &INTERRUPTED
}
