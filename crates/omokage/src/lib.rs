//! omokage: a talking head for any person. This library is the orchestration the `omokage`
//! binary (and a server) share: an [`Engine`] holding the dictionary and a voice, loaded once,
//! and the output writers. The pipeline stages live in their own crates:
//! `omokage-accent` (text -> moras with High/Low), `omokage-f0model` (rise/fall forces),
//! `omokage-synth` (HTS durations and vocoding), `omokage-data` (fetching the data).

pub mod analysis;
pub mod bust;
pub mod engine;
pub mod eyes;
pub mod lips;
pub mod output;
pub mod progress;
pub mod prosody;
pub mod styles;
pub mod talking;

pub use engine::{Engine, EngineError, SayOptions, Speech, SpeechPlan, TimedMora, TimedPhoneme};
