//! Streaming MP4 writer: H.264 (OpenH264) video + AAC-LC (rusty_aac) or Opus (opus-rs) audio,
//! muxed by muxide with `moov` before `mdat` (fast start).

use std::io::Write;
use std::path::{Path, PathBuf};

use muxide::api::{AacProfile, Muxer, MuxerBuilder};
use omokage_files::OutputFile;
use openh264::OpenH264API;
use openh264::encoder::{
    BitRate, Complexity, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, QpRange,
    RateControlMode, UsageType, VuiConfig,
};
use openh264::formats::YUVSlices;

use crate::color::rgba_to_i420;
use crate::error::{Result, VideoError};

/// Largest accepted width (OpenH264's limit is 3840x2160 or 2160x3840).
pub const MAX_LONG_SIDE: u32 = 3840;
/// Largest accepted shorter side.
pub const MAX_SHORT_SIDE: u32 = 2160;
/// Highest accepted frame rate.
pub const MAX_FPS: u32 = 120;

/// AAC-LC's encoder delay (priming) in samples: one frame. The first this-many input samples
/// are dropped so that audio sample 0 is presented at frame 0's time (see `Mp4Writer`).
pub const AAC_PRIMING_SAMPLES: usize = 1024;
/// Opus pre-skip muxide writes into `dOps`, equal to opus-rs's lookahead in `Audio` mode
/// (`Fs/400 + Fs/250` = 120 + 192 samples at 48 kHz). The first this-many input samples are
/// dropped so that audio sample 0 is presented at frame 0's time (see `Mp4Writer`).
pub const OPUS_PRE_SKIP: usize = 312;
const OPUS_FRAME: usize = 960; // 20 ms at 48 kHz

/// How the H.264 encoder spends bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateControl {
    /// Target bitrate in bits per second (OpenH264 bitrate mode).
    Bitrate(u32),
    /// Constant quantizer 10..=51 (lower is better and bigger; each +6 halves the bitrate).
    ConstantQp(u8),
}

impl Default for RateControl {
    /// Constant quantizer 26: about 1 Mbit/s for a 640x640 talking head at 25 fps.
    fn default() -> Self {
        RateControl::ConstantQp(26)
    }
}

/// Video settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VideoConfig {
    /// Width in pixels; even, 2..=3840.
    pub width: u32,
    /// Height in pixels; even, 2..=3840 (the shorter side at most 2160).
    pub height: u32,
    /// Frames per second, 1..=120. Frame `k` is shown at `k / fps` seconds.
    pub fps: u32,
    /// Bitrate or quantizer.
    pub rate: RateControl,
}

impl VideoConfig {
    /// `width` x `height` at `fps` with the default rate control (constant quantizer 26).
    pub fn new(width: u32, height: u32, fps: u32) -> Self {
        Self {
            width,
            height,
            fps,
            rate: RateControl::default(),
        }
    }

    /// Checks sizes, frame rate and rate control.
    pub fn validate(&self) -> Result<()> {
        validate_size(self.width, self.height)?;
        if !self.width.is_multiple_of(2) || !self.height.is_multiple_of(2) {
            return Err(VideoError::BadSize {
                width: self.width,
                height: self.height,
                reason: "H.264 4:2:0 needs even width and height (pad or crop the frames by one pixel)",
            });
        }
        if self.width.max(self.height) > MAX_LONG_SIDE
            || self.width.min(self.height) > MAX_SHORT_SIDE
        {
            return Err(VideoError::BadSize {
                width: self.width,
                height: self.height,
                reason: "larger than the H.264 encoder's limit of 3840x2160 (or 2160x3840)",
            });
        }
        if self.fps == 0 || self.fps > MAX_FPS {
            return Err(VideoError::BadFps(self.fps));
        }
        match self.rate {
            RateControl::Bitrate(b) if !(10_000..=100_000_000).contains(&b) => {
                Err(VideoError::BadRate {
                    what: "bitrate",
                    value: b,
                    range: "10000..=100000000 bit/s",
                })
            }
            RateControl::ConstantQp(q) if !(10..=51).contains(&q) => Err(VideoError::BadRate {
                what: "quantizer",
                value: u32::from(q),
                range: "10..=51",
            }),
            _ => Ok(()),
        }
    }
}

pub(crate) fn validate_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(VideoError::BadSize {
            width,
            height,
            reason: "width and height must be at least 1",
        });
    }
    if width > 16384 || height > 16384 {
        return Err(VideoError::BadSize {
            width,
            height,
            reason: "larger than 16384 pixels",
        });
    }
    Ok(())
}

/// Audio codec in the MP4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AudioCodec {
    /// AAC-LC (plays everywhere). Default.
    #[default]
    Aac,
    /// Opus (48 kHz only).
    Opus,
}

/// Audio settings. Audio is mono `f32` in `[-1, 1]`; sample 0 plays at frame 0's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AudioConfig {
    /// Sample rate of the pushed samples. AAC: 8000..=96000 standard rates; Opus: 48000.
    pub sample_rate_hz: u32,
    /// Codec.
    pub codec: AudioCodec,
    /// Bitrate in bits per second (mono). Default 96 kbit/s for AAC, 64 kbit/s for Opus.
    pub bitrate_bps: u32,
}

impl AudioConfig {
    /// 48 kHz AAC-LC at 96 kbit/s.
    pub fn aac_48k() -> Self {
        Self {
            sample_rate_hz: 48_000,
            codec: AudioCodec::Aac,
            bitrate_bps: 96_000,
        }
    }

    /// 48 kHz Opus at 64 kbit/s.
    pub fn opus_48k() -> Self {
        Self {
            sample_rate_hz: 48_000,
            codec: AudioCodec::Opus,
            bitrate_bps: 64_000,
        }
    }

    fn validate(&self) -> Result<()> {
        match self.codec {
            AudioCodec::Aac => {
                const RATES: [u32; 12] = [
                    96000, 88200, 64000, 48000, 44100, 32000, 24000, 22050, 16000, 12000, 11025,
                    8000,
                ];
                if !RATES.contains(&self.sample_rate_hz) {
                    return Err(VideoError::SampleRate {
                        rate: self.sample_rate_hz,
                        codec: "AAC",
                        supported: "8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000, 64000, 88200, 96000",
                    });
                }
            }
            AudioCodec::Opus => {
                if self.sample_rate_hz != 48_000 {
                    return Err(VideoError::SampleRate {
                        rate: self.sample_rate_hz,
                        codec: "Opus in MP4",
                        supported: "48000",
                    });
                }
            }
        }
        if !(8_000..=512_000).contains(&self.bitrate_bps) {
            return Err(VideoError::BadRate {
                what: "audio bitrate",
                value: self.bitrate_bps,
                range: "8000..=512000 bit/s",
            });
        }
        Ok(())
    }
}

impl Default for AudioConfig {
    fn default() -> Self {
        Self::aac_48k()
    }
}

/// What [`Mp4Writer::finish`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Mp4Stats {
    /// Video frames written.
    pub video_frames: u64,
    /// Audio access units (packets) written.
    pub audio_packets: u64,
    /// Audio samples pushed (before any priming compensation).
    pub audio_samples: u64,
    /// Duration of the video track in seconds (`frames / fps`).
    pub video_duration_secs: f64,
    /// Bytes in the file.
    pub bytes: u64,
}

/// Streaming MP4 writer. Push RGBA frames one at a time and the mono audio (any chunking,
/// before or after the frames); the input audio sample at index `i` is presented at
/// `i / sample_rate_hz` s and frame `k` at `k / fps` s (measured through ffmpeg: within
/// 0.1 ms). To get there without an edit list (muxide writes none), the codec delay's worth
/// of leading samples is dropped: 1024 for AAC (21.3 ms at 48 kHz), 312 for Opus (6.5 ms);
/// speech output starts with silence, so nothing audible is lost.
///
/// [`Mp4Writer::finish`] encodes the audio (unless [`Mp4Writer::encode_audio_ahead`]
/// started that on its own thread while the frames were pushed), writes the file (`moov`
/// first) to an exclusive hidden temporary ([`omokage_files::OutputFile`]) and renames it
/// into place; a character device (`/dev/null`) or a FIFO target is written through
/// instead, and a folder, a block device or a socket is refused by [`Mp4Writer::create`].
/// Dropped without `finish` (or failing, or interrupted by SIGINT/SIGTERM once the binary
/// installed `omokage_files::remove_temporaries_on_signal`), it removes the temporary
/// file: nothing half-written is left behind.
///
/// Encoded frames are held in memory until `finish` (the fast-start layout needs the sample
/// tables before the media data): about bitrate x duration, e.g. 1.3 MB for 10 s at 640x640.
pub struct Mp4Writer {
    video: VideoConfig,
    audio: Option<AudioConfig>,
    path: PathBuf,
    out: OutputFile,
    encoder: Encoder,
    muxer: Muxer<Vec<u8>>,
    y: Vec<u8>,
    u: Vec<u8>,
    v: Vec<u8>,
    frames: u64,
    samples: Vec<f32>,
    /// Samples pushed in all (`samples` is emptied when the audio is encoded ahead).
    audio_samples: u64,
    /// The audio's encoding thread ([`Mp4Writer::encode_audio_ahead`]); once started, no
    /// more audio is taken.
    ahead: Option<std::thread::JoinHandle<Result<Packets>>>,
    bitstream: Vec<u8>,
}

/// Encoded audio: each packet with its presentation time in seconds.
type Packets = Vec<(f64, Vec<u8>)>;

impl std::fmt::Debug for Mp4Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mp4Writer")
            .field("video", &self.video)
            .field("audio", &self.audio)
            .field("path", &self.path)
            .field("frames", &self.frames)
            .field("samples", &self.audio_samples)
            .field("encoding audio ahead", &self.ahead.is_some())
            .finish_non_exhaustive()
    }
}

impl Mp4Writer {
    /// Validates the settings, creates the temporary output file next to `path` and
    /// initialises the encoders. `audio: None` writes a video-only MP4.
    pub fn create(
        path: impl AsRef<Path>,
        video: VideoConfig,
        audio: Option<AudioConfig>,
    ) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        video.validate()?;
        if let Some(a) = &audio {
            a.validate()?;
        }

        let mut config = EncoderConfig::new()
            .usage_type(UsageType::CameraVideoRealTime)
            .skip_frames(false)
            .max_frame_rate(FrameRate::from_hz(video.fps as f32))
            .intra_frame_period(IntraFramePeriod::from_num_frames(video.fps * 2))
            .complexity(Complexity::Low)
            .scene_change_detect(false)
            .background_detection(false)
            .vui(VuiConfig::bt709());
        config = match video.rate {
            RateControl::Bitrate(bps) => config
                .rate_control_mode(RateControlMode::Bitrate)
                .bitrate(BitRate::from_bps(bps)),
            RateControl::ConstantQp(q) => config
                .rate_control_mode(RateControlMode::Quality)
                .qp(QpRange::new(q, q))
                .bitrate(BitRate::from_bps(100_000_000)),
        };
        let mut encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| VideoError::H264(e.to_string()))?;
        // OpenH264 warns at start-up that bitrate is not enforced without frame skipping
        // (disabled on purpose: every frame must be coded). Keep errors, drop warnings.
        let mut level: std::ffi::c_int = openh264_sys2::WELS_LOG_ERROR as std::ffi::c_int;
        // SAFETY: the pointer is valid for the call, the option is an int that OpenH264
        // copies, and TRACE_LEVEL is accepted before initialisation.
        unsafe {
            encoder.raw_api().set_option(
                openh264_sys2::ENCODER_OPTION_TRACE_LEVEL,
                (&raw mut level).cast(),
            );
        }

        let mut builder = MuxerBuilder::new(Vec::new())
            .video(
                muxide::api::VideoCodec::H264,
                video.width,
                video.height,
                f64::from(video.fps),
            )
            .with_fast_start(true);
        if let Some(a) = &audio {
            let codec = match a.codec {
                AudioCodec::Aac => muxide::api::AudioCodec::Aac(AacProfile::Lc),
                AudioCodec::Opus => muxide::api::AudioCodec::Opus,
            };
            builder = builder.audio(codec, a.sample_rate_hz, 1);
        }
        let muxer = builder
            .build()
            .map_err(|e| VideoError::Mux(e.to_string()))?;

        // Create the temporary last, so a configuration error leaves nothing behind.
        let out = OutputFile::create(&path)?;
        let (w, h) = (video.width as usize, video.height as usize);
        Ok(Self {
            video,
            audio,
            path,
            out,
            encoder,
            muxer,
            y: vec![0; w * h],
            u: vec![0; w * h / 4],
            v: vec![0; w * h / 4],
            frames: 0,
            samples: Vec::new(),
            audio_samples: 0,
            ahead: None,
            bitstream: Vec::new(),
        })
    }

    /// The video settings.
    pub fn video_config(&self) -> &VideoConfig {
        &self.video
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Encodes one RGBA frame (`width * height * 4` bytes, row-major, top row first; alpha is
    /// ignored). Frame `k` is shown from `k / fps` seconds.
    pub fn push_frame(&mut self, rgba: &[u8]) -> Result<()> {
        let (w, h) = (self.video.width as usize, self.video.height as usize);
        if rgba.len() != w * h * 4 {
            return Err(VideoError::FrameLength {
                index: self.frames,
                got: rgba.len(),
                expected: w * h * 4,
                width: self.video.width,
                height: self.video.height,
            });
        }
        rgba_to_i420(rgba, w, h, &mut self.y, &mut self.u, &mut self.v);
        let (y, u, v) = (
            std::mem::take(&mut self.y),
            std::mem::take(&mut self.u),
            std::mem::take(&mut self.v),
        );
        let coded = self.encode_planes(&y, &u, &v);
        (self.y, self.u, self.v) = (y, u, v);
        coded
    }

    /// Encodes one frame given as I420 planes packed one after the other (Y, then U, then
    /// V: `width * height * 3 / 2` bytes; BT.709 limited range, as
    /// [`crate::rgba_to_i420`] makes them), for a caller that converted its frames
    /// elsewhere (on the threads that render them). Frame `k` is shown from `k / fps`
    /// seconds.
    pub fn push_i420(&mut self, planes: &[u8]) -> Result<()> {
        let (w, h) = (self.video.width as usize, self.video.height as usize);
        if planes.len() != w * h * 3 / 2 {
            return Err(VideoError::FrameLength {
                index: self.frames,
                got: planes.len(),
                expected: w * h * 3 / 2,
                width: self.video.width,
                height: self.video.height,
            });
        }
        let (y, chroma) = planes.split_at(w * h);
        let (u, v) = chroma.split_at(w * h / 4);
        self.encode_planes(y, u, v)
    }

    /// Encodes and muxes the next frame from its I420 planes (sizes checked by the caller).
    fn encode_planes(&mut self, y: &[u8], u: &[u8], v: &[u8]) -> Result<()> {
        let (w, h) = (self.video.width as usize, self.video.height as usize);
        let yuv = YUVSlices::new((y, u, v), (w, h), (w, w / 2, w / 2));
        let ms = self.frames * 1000 / u64::from(self.video.fps);
        let stream = self
            .encoder
            .encode_at(&yuv, openh264::Timestamp::from_millis(ms))
            .map_err(|e| VideoError::H264(e.to_string()))?;
        let frame_type = stream.frame_type();
        self.bitstream.clear();
        stream.write_vec(&mut self.bitstream);
        if self.bitstream.is_empty() || frame_type == FrameType::Skip {
            return Err(VideoError::H264(format!(
                "frame {} was skipped by the encoder ({frame_type:?})",
                self.frames
            )));
        }
        let keyframe = matches!(frame_type, FrameType::IDR | FrameType::I);
        let pts = self.frames as f64 / f64::from(self.video.fps);
        self.muxer
            .write_video(pts, &self.bitstream, keyframe)
            .map_err(|e| VideoError::Mux(e.to_string()))?;
        self.frames += 1;
        Ok(())
    }

    /// Appends mono samples (at `sample_rate_hz`). Sample 0 of all pushed audio plays at the
    /// time of frame 0. Ignored (not an error) for a video-only writer.
    ///
    /// # Errors
    /// [`VideoError::AudioClosed`] after [`Mp4Writer::encode_audio_ahead`].
    pub fn push_audio(&mut self, samples: &[f32]) -> Result<()> {
        if self.ahead.is_some() {
            return Err(VideoError::AudioClosed);
        }
        if self.audio.is_some() {
            self.samples.extend_from_slice(samples);
            self.audio_samples += samples.len() as u64;
        }
        Ok(())
    }

    /// Starts encoding the audio pushed so far on a thread of its own, so that it runs while
    /// the frames are still being pushed; [`Mp4Writer::finish`] waits for it and writes its
    /// packets. Call it once the whole soundtrack is in: [`Mp4Writer::push_audio`] refuses
    /// audio after it. The file is the one `finish` alone would write. Does nothing for a
    /// video-only writer, with no audio pushed, or when called again.
    pub fn encode_audio_ahead(&mut self) {
        let Some(a) = self.audio else {
            return;
        };
        if self.ahead.is_some() || self.samples.is_empty() {
            return;
        }
        let samples = std::mem::take(&mut self.samples);
        self.ahead = Some(std::thread::spawn(move || encode_audio(&samples, &a)));
    }

    /// Encodes the audio, writes the MP4 and renames it into place.
    pub fn finish(self) -> Result<Mp4Stats> {
        let Mp4Writer {
            video,
            audio,
            path,
            mut out,
            mut muxer,
            frames,
            samples,
            audio_samples,
            ahead,
            ..
        } = self;
        if frames == 0 {
            return Err(VideoError::NoFrames);
        }
        let packets = match (ahead, audio) {
            (Some(thread), _) => thread.join().map_err(|_| VideoError::AudioThread)??,
            (None, Some(a)) if !samples.is_empty() => encode_audio(&samples, &a)?,
            _ => Vec::new(),
        };
        for (pts, packet) in &packets {
            muxer
                .write_audio(*pts, packet)
                .map_err(|e| VideoError::Mux(e.to_string()))?;
        }
        let audio_packets = packets.len() as u64;
        muxer
            .finish_in_place()
            .map_err(|e| VideoError::Mux(e.to_string()))?;
        let bytes = muxer.into_writer();
        out.write_all(&bytes).map_err(VideoError::io(&path))?;
        out.commit()?;
        Ok(Mp4Stats {
            video_frames: frames,
            audio_packets,
            audio_samples,
            video_duration_secs: frames as f64 / f64::from(video.fps),
            bytes: bytes.len() as u64,
        })
    }
}

/// AAC-LC: the decoder outputs one frame (1024 samples) of priming before the first input
/// sample, and muxide writes no edit list to hide it. So the first 1024 input samples are
/// dropped: decoded sample `k` (priming included) is input sample `k` for `k >= 1024`, i.e.
/// the audio timeline starts exactly at frame 0 and the first 21.3 ms (at 48 kHz) are lost
/// (silence in speech output).
fn encode_aac(samples: &[f32], a: &AudioConfig) -> Result<Packets> {
    let input = samples.get(AAC_PRIMING_SAMPLES..).unwrap_or(&[]);
    let mut enc = rusty_aac::AacEncoder::new(rusty_aac::AacEncoderConfig {
        bitrate_bps: a.bitrate_bps,
        ..Default::default()
    });
    // At least one block so the (priming-only) track is not empty.
    let silence = [0.0f32; 1];
    let input = if input.is_empty() {
        &silence[..]
    } else {
        input
    };
    enc.push_pcm(input, 1, a.sample_rate_hz)
        .map_err(|e| VideoError::Aac(e.to_string()))?;
    enc.finish();
    let mut packets = Vec::new();
    loop {
        let p = match enc.next_packet() {
            Ok(p) => p,
            Err(rusty_aac::Error::Eof) => break,
            Err(e) => return Err(VideoError::Aac(e.to_string())),
        };
        let mut adts = Vec::with_capacity(7 + p.data.len());
        adts.extend_from_slice(&rusty_aac::write_adts_header(&rusty_aac::AdtsHeader {
            object_type: 2,
            sample_rate: a.sample_rate_hz,
            channels: 1,
            frame_length: 7 + p.data.len(),
            header_len: 7,
        }));
        adts.extend_from_slice(&p.data);
        let pts = packets.len() as f64 * AAC_PRIMING_SAMPLES as f64 / f64::from(a.sample_rate_hz);
        packets.push((pts, adts));
    }
    Ok(packets)
}

/// Opus: opus-rs in `Audio` mode delays its output by 312 samples, which is the pre-skip
/// muxide writes into `dOps`. Decoders discard those 312 samples but, with no edit list, the
/// track's timeline still starts at the first *coded* sample, so the first kept sample is
/// presented at 312 / 48000 s (measured: ffmpeg puts the first decoded frame at pts 6.5 ms).
/// As for AAC, the first 312 input samples are therefore dropped: the sample presented at
/// time `t` is input sample `48000 t`. The last frame is padded with silence.
fn encode_opus(samples: &[f32], a: &AudioConfig) -> Result<Packets> {
    let mut enc = opus_rs::OpusEncoder::new(48_000, 1, opus_rs::Application::Audio)
        .map_err(|e| VideoError::Opus(e.to_string()))?;
    enc.bitrate_bps = a.bitrate_bps as i32;
    enc.complexity = 5;
    let samples = samples.get(OPUS_PRE_SKIP..).unwrap_or(&[]);
    // Coded length: the input plus the lookahead, so the last input sample is decoded too.
    let total = samples.len() + OPUS_PRE_SKIP;
    let n_frames = total.div_ceil(OPUS_FRAME);
    let mut frame = vec![0f32; OPUS_FRAME];
    let mut packet = vec![0u8; 4000];
    let mut packets = Vec::with_capacity(n_frames);
    for i in 0..n_frames {
        for (j, s) in frame.iter_mut().enumerate() {
            let x = samples.get(i * OPUS_FRAME + j).copied().unwrap_or(0.0);
            *s = if x.is_finite() {
                x.clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
        let len = enc
            .encode(&frame, OPUS_FRAME, &mut packet)
            .map_err(|e| VideoError::Opus(e.to_string()))?;
        let pts = (i * OPUS_FRAME) as f64 / 48_000.0;
        packets.push((pts, packet[..len].to_vec()));
    }
    Ok(packets)
}

/// The soundtrack's packets in `a`'s codec.
fn encode_audio(samples: &[f32], a: &AudioConfig) -> Result<Packets> {
    match a.codec {
        AudioCodec::Aac => encode_aac(samples, a),
        AudioCodec::Opus => encode_opus(samples, a),
    }
}
