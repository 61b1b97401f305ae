//! Shared set-up of the end-to-end tests: the real dictionary and voices, fetched into the
//! cache on first use, loaded once per test binary.

#![allow(dead_code)]

use std::sync::OnceLock;

use omokage::Engine;
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};
use omokage_synth::Voice;

pub fn cache() -> Cache {
    Cache::new(None).expect("cache folder")
}

pub fn front_end() -> &'static FrontEnd {
    static FRONT: OnceLock<FrontEnd> = OnceLock::new();
    FRONT.get_or_init(|| {
        let dict = cache()
            .dictionary(&StderrProgress::new())
            .expect("dictionary");
        FrontEnd::load(&dict).expect("load dictionary")
    })
}

pub fn voice(id: VoiceId) -> Voice {
    let path = cache().voice(id, &StderrProgress::new()).expect("voice");
    Voice::load(&path).expect("load voice")
}

/// An engine with the Mei voice.
pub fn engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        let dict = cache()
            .dictionary(&StderrProgress::new())
            .expect("dictionary");
        Engine::from_parts(
            FrontEnd::load(&dict).expect("dictionary"),
            voice(VoiceId::Mei),
        )
    })
}

/// Path of the built `omokage` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_omokage"))
}
