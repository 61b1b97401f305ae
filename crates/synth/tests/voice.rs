//! Synthesis against the real Mei voice: our plan-then-speak split reproduces jbonsai's own
//! engine exactly, and the plan's durations account for every sample.

use omokage_accent::FrontEnd;
use omokage_data::{Cache, Quiet, Voice as VoiceId};
use omokage_synth::{SynthError, Voice};

fn setup() -> (Voice, Vec<jlabel::Label>, std::path::PathBuf) {
    let cache = Cache::new(None).unwrap();
    let front = FrontEnd::load(&cache.dictionary(&Quiet).unwrap()).unwrap();
    let path = cache.voice(VoiceId::Mei, &Quiet).unwrap();
    let text = front.analyze("明日は晴れるでしょうか？").unwrap();
    let labels = text.sentences[0].labels().to_vec();
    (Voice::load(&path).unwrap(), labels, path)
}

#[test]
fn with_the_voices_own_f0_it_equals_jbonsai() {
    let (voice, labels, path) = setup();
    let plan = voice.plan(&labels, 1.0).unwrap();
    let ours = voice.speak_hts_f0(&plan);
    let engine = jbonsai::Engine::load([&path]).unwrap();
    let reference = engine.synthesize(labels).unwrap();
    assert_eq!(ours.len(), reference.len());
    let worst = ours
        .iter()
        .zip(&reference)
        .map(|(a, b)| (*a as f64 - (b / 32768.0).clamp(-1.0, 1.0)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "largest sample difference {worst}");
}

#[test]
fn plan_durations_account_for_every_sample() {
    let (voice, labels, _) = setup();
    for speed in [0.8, 1.0, 1.5] {
        let plan = voice.plan(&labels, speed).unwrap();
        assert_eq!(plan.phoneme_frames.len(), labels.len());
        let frames: usize = plan.phoneme_frames.iter().sum();
        assert_eq!(frames, plan.frames());
        let ln_f0 = vec![200f64.ln(); plan.frames()];
        let audio = voice.speak(&plan, &ln_f0).unwrap();
        assert_eq!(audio.len(), frames * voice.frame_samples());
    }
    let slow: usize = voice
        .plan(&labels, 0.8)
        .unwrap()
        .phoneme_frames
        .iter()
        .sum();
    let fast: usize = voice
        .plan(&labels, 1.5)
        .unwrap()
        .phoneme_frames
        .iter()
        .sum();
    assert!(
        fast * 3 < slow * 2,
        "{fast} frames at 1.5x vs {slow} at 0.8x"
    );
}

#[test]
fn aligned_plans_keep_the_given_durations() {
    let (voice, labels, _) = setup();
    let given: Vec<usize> = (0..labels.len()).map(|i| 10 + 3 * (i % 4)).collect();
    let plan = voice.plan_aligned(&labels, &given).unwrap();
    assert_eq!(plan.phoneme_frames, given);
    assert!(matches!(
        voice.plan_aligned(&labels, &given[1..]),
        Err(SynthError::DurationCount { .. })
    ));
}

#[test]
fn bad_f0_contours_are_errors() {
    let (voice, labels, _) = setup();
    let plan = voice.plan(&labels, 1.0).unwrap();
    assert!(matches!(
        voice.speak(&plan, &[5.0; 3]),
        Err(SynthError::F0Length { .. })
    ));
    let mut ln_f0 = vec![5.0; plan.frames()];
    let voiced = plan.voiced.iter().position(|&v| v).unwrap();
    ln_f0[voiced] = f64::NAN;
    assert!(matches!(
        voice.speak(&plan, &ln_f0),
        Err(SynthError::F0Value { .. })
    ));
    assert!(matches!(
        voice.plan(&labels, 0.0),
        Err(SynthError::Speed(_))
    ));
    assert!(matches!(voice.plan(&[], 1.0), Err(SynthError::NoLabels)));
}

#[test]
fn a_missing_or_broken_voice_file_is_an_error() {
    let dir = std::env::temp_dir().join(format!("omokage-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.htsvoice");
    std::fs::write(&broken, b"[GLOBAL]\nnot a voice").unwrap();
    assert!(matches!(
        Voice::load(&broken),
        Err(SynthError::Voice { .. })
    ));
    assert!(matches!(
        Voice::load(&dir.join("missing.htsvoice")),
        Err(SynthError::Voice { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}
