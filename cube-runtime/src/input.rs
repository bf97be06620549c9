//! Reading the files a user names (problem files, guesses, references)
//! with a size limit: a path such as `/dev/zero` or a multi-gigabyte file
//! must be an error, not a read until memory runs out.

use std::io::Read;
use std::path::Path;

/// Largest trajectory CSV read (a guess, a reference, a run to plot):
/// N = 100 000 knots of a 10-state model with forces and slacks is about
/// 60 MB of text.
pub const MAX_TRAJECTORY_BYTES: u64 = 256 << 20;

/// Largest TOML problem or run file read.
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// The text of `path`, refusing more than `limit` bytes and text that is
/// not UTF-8; the message names the path.
pub fn read_text(path: &Path, limit: u64) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if bytes.len() as u64 > limit {
        return Err(format!("{}: larger than the {} MiB this input may have", path.display(), limit >> 20));
    }
    String::from_utf8(bytes).map_err(|e| format!("{}: not UTF-8 text (byte {})", path.display(), e.utf8_error().valid_up_to()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_file_is_refused_at_the_limit() {
        let e = read_text(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.contains("/dev/zero") && e.contains("1 MiB"), "{e}");
    }

    #[test]
    fn a_missing_file_is_named() {
        let e = read_text(Path::new("/no/such/file.csv"), 10).unwrap_err();
        assert!(e.contains("/no/such/file.csv"), "{e}");
    }
}
