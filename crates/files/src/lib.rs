//! Safe file input and output for every omokage stage.
//!
//! Every file omokage writes goes through [`OutputFile`] (one file) or [`OutputDir`] (a
//! folder such as a person directory): the data goes to an exclusive, unguessable, hidden
//! temporary beside the target, which is renamed into place only when it is complete, so a
//! failure or an interruption never leaves a half-written file and never destroys the old
//! one. Targets that are not regular files are never replaced: character devices
//! (`/dev/null`, a terminal) and FIFOs are written through, folders, block devices and
//! sockets are refused. Symbolic links are followed, and a planted temporary name is never
//! opened (`O_EXCL`). [`remove_temporaries_on_signal`] removes the live temporaries when the
//! process is interrupted. Companion outputs (a WAV and its label file) are written with
//! [`prepare_file`] and made visible together with [`commit_all`]. [`check_distinct`]
//! compares inputs and outputs by file identity, so an output never overwrites an input.
//!
//! Every file omokage reads goes through [`input`]: regular files only (a FIFO or a device
//! neither blocks nor floods), bounded by a [`Limit`] per kind of input, and a file that
//! changes length while it is read is reported as truncated.
//!
//! ```
//! use omokage_files::{Limit, check_distinct, input, write_bytes};
//!
//! let dir = std::env::temp_dir().join(format!("omokage-files-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let text = dir.join("text.txt");
//! let out = dir.join("out.txt");
//! write_bytes(&text, "今日は".as_bytes())?;
//! // an output may not overwrite an input
//! assert!(check_distinct(&[text.as_path()], &[text.as_path()]).is_err());
//! check_distinct(&[text.as_path()], &[out.as_path()])?;
//! assert_eq!(input::read_text(&text, Limit::TEXT)?, "今日は");
//! // a FIFO or a device is refused as an input instead of blocking
//! assert!(input::read_text(std::path::Path::new("/dev/zero"), Limit::TEXT).is_err());
//! std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

mod cleanup;
mod error;
mod identity;
pub mod input;
mod output;

pub use cleanup::remove_temporaries_on_signal;
pub use error::{FilesError, Result};
pub use identity::check_distinct;
pub use input::Limit;
pub use output::{
    FIFO_WAIT, OutputDir, OutputFile, commit_all, prepare_file, write_bytes, write_file,
};
