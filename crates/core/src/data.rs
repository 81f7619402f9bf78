//! Where the real RoboCook data is: `assets/robocook-real` in this repository (the public release's clouds, MIT, see
//! its README), or the folder `ROBOCOOK_REAL_DATA` names. Every command, test and bench that reads the real data asks
//! [`real_data_dir`], so there is one default and one override.
use std::path::PathBuf;

/// The environment variable that points at another copy of the real data.
pub const REAL_DATA_ENV: &str = "ROBOCOOK_REAL_DATA";

/// The real data's root: `$ROBOCOOK_REAL_DATA` when set and not empty, else the repository's
/// `assets/robocook-real` (found from this crate's source folder, so a binary built from a checkout finds it from any
/// working directory).
pub fn real_data_dir() -> PathBuf {
    match std::env::var_os(REAL_DATA_ENV) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => {
            let shipped = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/robocook-real"));
            // without the `crates/core/../..` in messages, where the folder is there to resolve
            shipped.canonicalize().unwrap_or(shipped)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_real_data_is_found_by_default() {
        // The test runner may set the override; the shipped copy must be where the default points either way.
        let shipped = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/robocook-real"));
        assert!(shipped.join("letters/R/target/target_300.npy").is_file(), "{}", shipped.display());
        assert!(shipped.join("LICENSE").is_file());
        if std::env::var_os(REAL_DATA_ENV).is_none() {
            assert_eq!(real_data_dir(), shipped.canonicalize().unwrap());
        }
    }
}
