//! The byte layout of a checkpoint: header (magic, version, length, CRC-32) and the
//! postcard payload, [`SavedState`] first and the histories last; older versions read.

use super::CheckpointError;
use crate::state::State;
use dem_core::{Domain, EngineSettings, Grains, Vec3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Magic bytes at the start of every checkpoint.
pub const MAGIC: [u8; 8] = *b"DEMCKPT\0";
/// The format version this crate writes and reads.
pub const FORMAT_VERSION: u32 = 8;
/// The oldest format version this crate still reads (version 3 had no
/// [`SavedState::preparation`], it reads as `None`; versions 3 and 4 had no
/// [`SavedState::reorder_clock`], they read as 0: they were written right after a
/// re-ordering; versions 3 to 5 had no [`SavedState::wall_loads`], they read as none:
/// their walls did not move along z; versions 3 to 6 had no [`SavedState::wall_gap`],
/// it reads as 0, the state's own gap; versions 3 to 7 had no
/// [`SavedState::energy_tally`], it reads as none: no tally was kept).
pub const OLDEST_READABLE_VERSION: u32 = 3;
/// Bytes of the header before the payload.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Everything of a run but the contact histories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedState {
    /// Grains, forces and torques included.
    pub grains: Grains,
    /// The box with its walls (and their velocities).
    pub domain: Domain,
    /// Engine settings.
    pub settings: EngineSettings,
    /// Step number.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
    /// Accumulated shear strain `γ`.
    pub strain: f64,
    /// State of the random generator (serialized by its owner).
    pub rng_state: Vec<u8>,
    /// The study configuration, as TOML text.
    pub config_toml: String,
    /// Free-form stage name (`"prepared-unmixed"`, `"shear"`, …).
    pub stage: String,
    /// Where the preparation protocol stood, for a checkpoint taken during it (format
    /// version 4 on).
    pub preparation: Option<dem_core::PreparationState>,
    /// The engine's re-ordering clock ([`dem_core::Simulation::reorder_clock`]), so that
    /// the restored engine re-orders the grains at the steps the saved one would have
    /// (format version 5 on).
    pub reorder_clock: u64,
    /// The loads of the walls that move along z ([`dem_core::Simulation::wall_loads`]),
    /// so that a pressure-driven wall kicks on as the saved one would have (format
    /// version 6 on).
    pub wall_loads: Vec<(dem_core::WallSide, f64)>,
    /// The wall gap the run's scales (wall speed, strain) were set from: the gap at the
    /// shear's start, which a wall driven along z leaves (format version 7 on; 0: not
    /// recorded, the state's own gap is meant).
    pub wall_gap: f64,
    /// The engine's energy tally ([`dem_core::Simulation::energy_tally`]), so that a
    /// resumed run's `energy.csv` continues as if never stopped (format version 8 on).
    pub energy_tally: Option<dem_core::EnergyTally>,
}

/// [`SavedState`] as format version 7 wrote it.
#[derive(Deserialize)]
struct SavedStateV7 {
    grains: Grains,
    domain: Domain,
    settings: EngineSettings,
    step: u64,
    time: f64,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: String,
    preparation: Option<dem_core::PreparationState>,
    reorder_clock: u64,
    wall_loads: Vec<(dem_core::WallSide, f64)>,
    wall_gap: f64,
}

impl From<SavedStateV7> for SavedState {
    fn from(v: SavedStateV7) -> Self {
        Self {
            grains: v.grains,
            domain: v.domain,
            settings: v.settings,
            step: v.step,
            time: v.time,
            strain: v.strain,
            rng_state: v.rng_state,
            config_toml: v.config_toml,
            stage: v.stage,
            preparation: v.preparation,
            reorder_clock: v.reorder_clock,
            wall_loads: v.wall_loads,
            wall_gap: v.wall_gap,
            energy_tally: None,
        }
    }
}

/// [`SavedState`] as format version 6 wrote it.
#[derive(Deserialize)]
struct SavedStateV6 {
    grains: Grains,
    domain: Domain,
    settings: EngineSettings,
    step: u64,
    time: f64,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: String,
    preparation: Option<dem_core::PreparationState>,
    reorder_clock: u64,
    wall_loads: Vec<(dem_core::WallSide, f64)>,
}

impl From<SavedStateV6> for SavedState {
    fn from(v: SavedStateV6) -> Self {
        Self {
            grains: v.grains,
            domain: v.domain,
            settings: v.settings,
            step: v.step,
            time: v.time,
            strain: v.strain,
            rng_state: v.rng_state,
            config_toml: v.config_toml,
            stage: v.stage,
            preparation: v.preparation,
            reorder_clock: v.reorder_clock,
            wall_loads: v.wall_loads,
            wall_gap: 0.0,
            energy_tally: None,
        }
    }
}

/// [`SavedState`] as format version 5 wrote it.
#[derive(Deserialize)]
struct SavedStateV5 {
    grains: Grains,
    domain: Domain,
    settings: EngineSettings,
    step: u64,
    time: f64,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: String,
    preparation: Option<dem_core::PreparationState>,
    reorder_clock: u64,
}

impl From<SavedStateV5> for SavedState {
    fn from(v: SavedStateV5) -> Self {
        Self {
            grains: v.grains,
            domain: v.domain,
            settings: v.settings,
            step: v.step,
            time: v.time,
            strain: v.strain,
            rng_state: v.rng_state,
            config_toml: v.config_toml,
            stage: v.stage,
            preparation: v.preparation,
            reorder_clock: v.reorder_clock,
            wall_loads: Vec::new(),
            wall_gap: 0.0,
            energy_tally: None,
        }
    }
}

/// [`SavedState`] as format version 4 wrote it.
#[derive(Deserialize)]
struct SavedStateV4 {
    grains: Grains,
    domain: Domain,
    settings: EngineSettings,
    step: u64,
    time: f64,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: String,
    preparation: Option<dem_core::PreparationState>,
}

impl From<SavedStateV4> for SavedState {
    fn from(v: SavedStateV4) -> Self {
        Self {
            grains: v.grains,
            domain: v.domain,
            settings: v.settings,
            step: v.step,
            time: v.time,
            strain: v.strain,
            rng_state: v.rng_state,
            config_toml: v.config_toml,
            stage: v.stage,
            preparation: v.preparation,
            reorder_clock: 0,
            wall_loads: Vec::new(),
            wall_gap: 0.0,
            energy_tally: None,
        }
    }
}

/// [`SavedState`] as format version 3 wrote it.
#[derive(Deserialize)]
struct SavedStateV3 {
    grains: Grains,
    domain: Domain,
    settings: EngineSettings,
    step: u64,
    time: f64,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: String,
}

impl From<SavedStateV3> for SavedState {
    fn from(v: SavedStateV3) -> Self {
        Self {
            grains: v.grains,
            domain: v.domain,
            settings: v.settings,
            step: v.step,
            time: v.time,
            strain: v.strain,
            rng_state: v.rng_state,
            config_toml: v.config_toml,
            stage: v.stage,
            preparation: None,
            reorder_clock: 0,
            wall_loads: Vec::new(),
            wall_gap: 0.0,
            energy_tally: None,
        }
    }
}

/// Decodes the state at the start of a payload of format `version`.
fn take_state(version: u32, payload: &[u8]) -> Result<(SavedState, &[u8]), CheckpointError> {
    if version == 3 {
        let (v3, rest): (SavedStateV3, _) =
            postcard::take_from_bytes(payload).map_err(decode_error)?;
        Ok((v3.into(), rest))
    } else if version == 4 {
        let (v4, rest): (SavedStateV4, _) =
            postcard::take_from_bytes(payload).map_err(decode_error)?;
        Ok((v4.into(), rest))
    } else if version == 5 {
        let (v5, rest): (SavedStateV5, _) =
            postcard::take_from_bytes(payload).map_err(decode_error)?;
        Ok((v5.into(), rest))
    } else if version == 6 {
        let (v6, rest): (SavedStateV6, _) =
            postcard::take_from_bytes(payload).map_err(decode_error)?;
        Ok((v6.into(), rest))
    } else if version == 7 {
        let (v7, rest): (SavedStateV7, _) =
            postcard::take_from_bytes(payload).map_err(decode_error)?;
        Ok((v7.into(), rest))
    } else {
        postcard::take_from_bytes(payload).map_err(decode_error)
    }
}

impl Default for SavedState {
    fn default() -> Self {
        Self {
            grains: Grains::new(),
            domain: Domain::open(Vec3::zeros(), Vec3::repeat(1.0)),
            settings: EngineSettings::default(),
            step: 0,
            time: 0.0,
            strain: 0.0,
            rng_state: Vec::new(),
            config_toml: String::new(),
            stage: String::new(),
            preparation: None,
            reorder_clock: 0,
            wall_loads: Vec::new(),
            wall_gap: 0.0,
            energy_tally: None,
        }
    }
}

impl SavedState {
    /// The part the file formats exchange.
    pub fn to_state(&self) -> State {
        State {
            grains: self.grains.clone(),
            domain: self.domain.clone(),
            step: self.step,
            time: self.time,
        }
    }

    /// A saved state of `state` with default settings and the given stage.
    pub fn from_state(state: &State, stage: &str) -> Self {
        Self {
            grains: state.grains.clone(),
            domain: state.domain.clone(),
            step: state.step,
            time: state.time,
            stage: stage.to_string(),
            ..Self::default()
        }
    }
}

/// A full checkpoint, generic over the pair history `H` and the wall history `W`.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint<H, W> {
    /// Grains, box, settings, clock, generator, configuration, stage.
    pub state: SavedState,
    /// Non-default pair histories keyed by ordered ids `(id_i, id_j)`.
    pub pair_histories: Vec<(u64, u64, H)>,
    /// Non-default wall histories keyed by grain id and wall side.
    pub wall_histories: Vec<(u64, dem_core::WallSide, W)>,
}

/// Encodes a checkpoint into the file layout of the module docs.
pub fn encode<H: Serialize, W: Serialize>(
    ckpt: &Checkpoint<H, W>,
) -> Result<Vec<u8>, CheckpointError> {
    let enc = |e: postcard::Error| CheckpointError::Encode(e.to_string());
    let mut payload = postcard::to_stdvec(&ckpt.state).map_err(enc)?;
    let histories =
        postcard::to_stdvec(&(&ckpt.pair_histories, &ckpt.wall_histories)).map_err(enc)?;
    payload.extend_from_slice(&histories);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Checks magic, version, length and checksum; returns the version and the payload.
fn verified_payload(bytes: &[u8]) -> Result<(u32, &[u8]), CheckpointError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            CheckpointError::Truncated {
                expected: HEADER_LEN as u64,
                found: bytes.len() as u64,
            }
        } else {
            CheckpointError::BadMagic
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(CheckpointError::Truncated {
            expected: HEADER_LEN as u64,
            found: bytes.len() as u64,
        });
    }
    let u32_at =
        |k: usize| u32::from_le_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    let version = u32_at(8);
    if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(CheckpointError::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let mut len_bytes = [0u8; 8];
    len_bytes.copy_from_slice(&bytes[12..20]);
    let len = u64::from_le_bytes(len_bytes);
    let stored = u32_at(20);
    let available = (bytes.len() - HEADER_LEN) as u64;
    if len > available {
        return Err(CheckpointError::Truncated {
            expected: HEADER_LEN as u64 + len,
            found: bytes.len() as u64,
        });
    }
    if len < available {
        return Err(CheckpointError::TrailingBytes(available - len));
    }
    let payload = &bytes[HEADER_LEN..];
    let computed = crc32fast::hash(payload);
    if computed != stored {
        return Err(CheckpointError::Checksum { stored, computed });
    }
    Ok((version, payload))
}

fn decode_error(e: postcard::Error) -> CheckpointError {
    CheckpointError::Decode(e.to_string())
}

/// Pair and wall histories as stored after the state.
type Histories<H, W> = (Vec<(u64, u64, H)>, Vec<(u64, dem_core::WallSide, W)>);

/// Decodes a checkpoint, checking magic, version, length and checksum first.
pub fn decode<H: DeserializeOwned, W: DeserializeOwned>(
    bytes: &[u8],
) -> Result<Checkpoint<H, W>, CheckpointError> {
    let (version, payload) = verified_payload(bytes)?;
    let (state, rest) = take_state(version, payload)?;
    let ((pair_histories, wall_histories), rest): (Histories<H, W>, _) =
        postcard::take_from_bytes(rest).map_err(decode_error)?;
    if !rest.is_empty() {
        return Err(CheckpointError::Decode(format!(
            "{} bytes left after the histories",
            rest.len()
        )));
    }
    Ok(Checkpoint {
        state,
        pair_histories,
        wall_histories,
    })
}

/// Decodes only the [`SavedState`] (no history types needed).
pub fn decode_state(bytes: &[u8]) -> Result<SavedState, CheckpointError> {
    let (version, payload) = verified_payload(bytes)?;
    Ok(take_state(version, payload)?.0)
}
