// styles.js - the style page: recordings in, a learned speaking style out.
//
// The reading list of `omokage learn --script` (GET /api/script) is shown with a Record /
// Stop button per sentence: the microphone is captured as PCM by an AudioWorklet (a
// ScriptProcessor where there is none) and encoded here as a 16-bit mono WAV at the audio
// context's rate (MediaRecorder would give WebM, which the server does not read). WAV + .txt
// files can be added too, paired by file stem (`03.wav` with `03.txt`). "Learn the style"
// sends them all to POST /api/styles/NAME, which learns the style with `omokage learn`'s
// code and saves it in the studio's folder; the page shows how well it predicts new
// sentences (cross-validated %, first) and fits its recordings (fit %), both as the mean
// absolute relative deviation of F0, with the server's advice when more recordings would
// help, and announces the new style
// with the `omokage:styles` event, on which the speak page lists and chooses it.
//
// `window.omokageStyles` exposes the page for tests and the curious:
// - `learn(name, recordings, replace = false, voice)`: `recordings` are `[{wav, text,
//   name?}]` with `wav` an ArrayBuffer (or typed array, or Blob) of a WAV file; resolves
//   with the server's answer, rejects with its error;
// - `record.start(index)` / `record.stop()`: records sentence `index` (0-based) of the
//   reading list; `stop` resolves with the take `{wav, sample_rate_hz, samples,
//   duration_s, text}` (`wav` an ArrayBuffer, `duration_s` seconds) and keeps it for
//   "Learn the style"; `recordFor(index, seconds)` does both;
// - `takes` (the recorded takes by sentence index), `files` (the WAV + .txt pairs added),
//   `script` (the reading list), `encodeWav(samples, rate)`, `recordings()` (what "Learn
//   the style" would send), `last` (the server's last answer or `{error, status}`),
//   `ready` (true once the reading list is shown).

const page = document.getElementById('style-page');

const state = {
  script: [],
  takes: new Map(),
  files: [],
  recording: null,
  last: null,
  ready: false,
  learn,
  record: { start: startRecording, stop: stopRecording },
  recordFor,
  encodeWav,
  recordings: collectRecordings,
};
window.omokageStyles = state;

// ---------------------------------------------------------------- the page's DOM

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === 'style') Object.assign(node.style, v);
    else if (k in node) node[k] = v;
    else node.setAttribute(k, v);
  }
  node.append(...children);
  return node;
}

const ui = {
  name: el('input', { id: 'style-name', placeholder: 'my_style', pattern: '[A-Za-z0-9_.-]+' }),
  voice: el('select', { id: 'style-voice' }, new Option('mei', 'mei', true, true), new Option('nitech', 'nitech')),
  replace: el('input', { id: 'style-replace', type: 'checkbox' }),
  list: el('ol', { id: 'style-script', style: { margin: '0', paddingLeft: '1.6rem', display: 'flex', flexDirection: 'column', gap: '0.35rem' } }),
  files: el('input', { id: 'style-files', type: 'file', multiple: true, accept: '.wav,.txt,audio/wav,audio/x-wav,text/plain' }),
  pairs: el('span', { id: 'style-pairs', className: 'hint' }),
  learn: el('button', { id: 'style-learn', className: 'primary', type: 'button' }, 'Learn the style'),
  status: el('div', { id: 'style-status', role: 'status', style: { fontSize: '0.9rem', color: '#444', minHeight: '1.3em' } }),
  result: el('pre', { id: 'style-result', style: { whiteSpace: 'pre-wrap', fontSize: '0.8rem', margin: '0' } }),
};

page.append(
  el('strong', {}, 'A speaking style from recordings'),
  el('span', { className: 'hint' },
    'Read the sentences below into the microphone (Record, read, Stop), or add WAV files with ',
    'their transcripts (03.wav with 03.txt), then learn: the style is fitted to your pitch ',
    'patterns and appears in the Style list above. Four or more sentences make a better style.'),
  el('div', { className: 'row' },
    el('label', {}, 'Style name', ui.name),
    el('label', {}, 'Voice (for the alignment)', ui.voice),
    el('label', { style: { flexDirection: 'row', alignItems: 'center', gap: '0.4rem' } }, ui.replace, 'Replace a style of that name')),
  ui.list,
  el('label', {}, 'WAV + transcript files (.wav and .txt of the same name)', ui.files),
  ui.pairs,
  el('div', { className: 'row' }, ui.learn),
  ui.status,
  ui.result,
);

function status(msg, error = false) {
  ui.status.textContent = msg;
  ui.status.style.color = error ? '#b00020' : '#444';
}

// ---------------------------------------------------------------- the reading list

function showScript() {
  ui.list.replaceChildren(...state.script.map((text, i) => {
    const button = el('button', { type: 'button', className: 'style-record' }, 'Record');
    button.dataset.index = i;
    button.addEventListener('click', () => {
      const busy = state.recording && state.recording.index === i;
      (busy ? stopRecording() : startRecording(i)).catch((e) => status(e.message, true));
    });
    const took = el('span', { className: 'hint style-take' });
    const li = el('li', {},
      el('div', { className: 'row', style: { alignItems: 'center' } },
        el('span', { style: { flex: '1', minWidth: '12rem' } }, text), button, took));
    li.dataset.index = i;
    return li;
  }));
}

function showTake(index) {
  const li = ui.list.children[index];
  if (!li) return;
  const button = li.querySelector('.style-record');
  const recording = state.recording && state.recording.index === index;
  button.textContent = recording ? 'Stop' : (state.takes.has(index) ? 'Record again' : 'Record');
  li.style.background = recording ? '#fde8df' : '';
  const took = li.querySelector('.style-take');
  const old = li.querySelector('audio');
  if (old) {
    URL.revokeObjectURL(old.src);
    old.remove();
  }
  const take = state.takes.get(index);
  took.textContent = recording ? 'recording ...' : (take ? `${take.duration_s.toFixed(1)} s` : '');
  if (take && !recording) {
    const audio = el('audio', { controls: true, preload: 'none', style: { height: '2rem' } });
    audio.src = URL.createObjectURL(new Blob([take.wav], { type: 'audio/wav' }));
    li.firstChild.append(audio);
  }
}

// ---------------------------------------------------------------- the microphone

// Collects the input's samples (channels averaged) and posts them in blocks of 4096; on
// 'flush' posts what is left, then 'flushed'.
const CAPTURE_WORKLET = `
class OmokageCapture extends AudioWorkletProcessor {
  constructor() {
    super();
    this.block = new Float32Array(4096);
    this.used = 0;
    this.port.onmessage = (e) => {
      if (e.data === 'flush') {
        if (this.used) this.port.postMessage(this.block.slice(0, this.used));
        this.used = 0;
        this.port.postMessage('flushed');
      }
    };
  }
  process(inputs) {
    const channels = inputs[0] || [];
    if (!channels.length) return true;
    const n = channels[0].length;
    for (let i = 0; i < n; i++) {
      let s = 0;
      for (const c of channels) s += c[i];
      this.block[this.used++] = s / channels.length;
      if (this.used === this.block.length) {
        this.port.postMessage(this.block.slice());
        this.used = 0;
      }
    }
    return true;
  }
}
registerProcessor('omokage-capture', OmokageCapture);
`;

// Starts recording sentence `index` of the reading list (a take in progress is stopped and
// kept first).
async function startRecording(index) {
  if (state.recording) await stopRecording();
  if (!navigator.mediaDevices?.getUserMedia) {
    throw new Error('this browser gives no microphone here (open the studio at http://127.0.0.1 or localhost)');
  }
  const stream = await navigator.mediaDevices.getUserMedia({
    audio: { channelCount: 1, echoCancellation: false, noiseSuppression: false, autoGainControl: false },
  });
  const ctx = new AudioContext();
  const chunks = [];
  let node;
  let flush;
  try {
    await ctx.resume();
    const source = ctx.createMediaStreamSource(stream);
    if (ctx.audioWorklet) {
      const url = URL.createObjectURL(new Blob([CAPTURE_WORKLET], { type: 'text/javascript' }));
      try {
        await ctx.audioWorklet.addModule(url);
      } finally {
        URL.revokeObjectURL(url);
      }
      node = new AudioWorkletNode(ctx, 'omokage-capture');
      let flushed = null;
      node.port.onmessage = (e) => {
        if (e.data === 'flushed') flushed?.();
        else chunks.push(e.data);
      };
      flush = () => new Promise((resolve) => {
        flushed = resolve;
        node.port.postMessage('flush');
      });
    } else {
      node = ctx.createScriptProcessor(4096, 1, 1);
      node.onaudioprocess = (e) => {
        const input = e.inputBuffer;
        const out = new Float32Array(input.length);
        for (let c = 0; c < input.numberOfChannels; c++) {
          const data = input.getChannelData(c);
          for (let i = 0; i < out.length; i++) out[i] += data[i] / input.numberOfChannels;
        }
        chunks.push(out);
      };
      flush = async () => {};
    }
    // Pulled by the destination, heard by nobody.
    const mute = ctx.createGain();
    mute.gain.value = 0;
    source.connect(node);
    node.connect(mute);
    mute.connect(ctx.destination);
  } catch (e) {
    for (const t of stream.getTracks()) t.stop();
    ctx.close();
    throw e;
  }
  state.recording = { index, stream, ctx, node, chunks, flush, started: performance.now() };
  showTake(index);
  status(`recording sentence ${index + 1}: read it, then press Stop`);
}

// Stops the recording; resolves with the take (see the header), kept for learning.
async function stopRecording() {
  const rec = state.recording;
  if (!rec) throw new Error('nothing is being recorded');
  state.recording = null;
  try {
    await rec.flush();
  } finally {
    for (const t of rec.stream.getTracks()) t.stop();
    rec.node.disconnect();
    await rec.ctx.close();
  }
  const n = rec.chunks.reduce((s, c) => s + c.length, 0);
  const samples = new Float32Array(n);
  let at = 0;
  for (const c of rec.chunks) {
    samples.set(c, at);
    at += c.length;
  }
  const rate = rec.ctx.sampleRate;
  const take = {
    wav: encodeWav(samples, rate),
    sample_rate_hz: rate,
    samples: n,
    duration_s: n / rate,
    text: state.script[rec.index] ?? '',
  };
  if (n === 0) {
    showTake(rec.index);
    throw new Error('the microphone gave no sound: check that the browser may use it');
  }
  state.takes.set(rec.index, take);
  showTake(rec.index);
  status(`sentence ${rec.index + 1}: ${take.duration_s.toFixed(1)} s recorded`);
  return take;
}

// Records sentence `index` for `seconds` seconds.
async function recordFor(index, seconds) {
  await startRecording(index);
  await new Promise((resolve) => setTimeout(resolve, seconds * 1000));
  return stopRecording();
}

// Float samples in [-1, 1] at `rate` Hz as a 16-bit PCM mono WAV file (an ArrayBuffer).
function encodeWav(samples, rate) {
  const buffer = new ArrayBuffer(44 + 2 * samples.length);
  const v = new DataView(buffer);
  const text = (at, s) => { for (let i = 0; i < s.length; i++) v.setUint8(at + i, s.charCodeAt(i)); };
  text(0, 'RIFF');
  v.setUint32(4, 36 + 2 * samples.length, true);
  text(8, 'WAVE');
  text(12, 'fmt ');
  v.setUint32(16, 16, true);
  v.setUint16(20, 1, true); // PCM
  v.setUint16(22, 1, true); // mono
  v.setUint32(24, rate, true);
  v.setUint32(28, rate * 2, true); // bytes per second
  v.setUint16(32, 2, true); // bytes per frame
  v.setUint16(34, 16, true); // bits per sample
  text(36, 'data');
  v.setUint32(40, 2 * samples.length, true);
  for (let i = 0; i < samples.length; i++) {
    const s = Math.max(-1, Math.min(1, samples[i] || 0));
    v.setInt16(44 + 2 * i, Math.round(s * 32767), true);
  }
  return buffer;
}

// ---------------------------------------------------------------- WAV + .txt files

function pairFiles(list) {
  const byStem = new Map();
  for (const f of list) {
    const m = /^(.*)\.([^.]+)$/.exec(f.name);
    if (!m) continue;
    const [, stem, ext] = m;
    const entry = byStem.get(stem) ?? { name: stem };
    if (ext.toLowerCase() === 'wav') entry.wav = f;
    else if (ext.toLowerCase() === 'txt') entry.txt = f;
    else continue;
    byStem.set(stem, entry);
  }
  const pairs = [...byStem.values()].filter((e) => e.wav && e.txt);
  pairs.sort((a, b) => a.name.localeCompare(b.name));
  const lonely = [...byStem.values()].filter((e) => !(e.wav && e.txt))
    .map((e) => (e.wav ? `${e.wav.name} (no ${e.name}.txt)` : `${e.txt.name} (no ${e.name}.wav)`));
  return { pairs, lonely };
}

ui.files.addEventListener('change', () => {
  const { pairs, lonely } = pairFiles(ui.files.files);
  state.files = pairs;
  const parts = [`${pairs.length} recording${pairs.length === 1 ? '' : 's'} with transcripts`
    + (pairs.length ? `: ${pairs.map((p) => p.name).join(', ')}` : '')];
  if (lonely.length) parts.push(`left out: ${lonely.join(', ')}`);
  ui.pairs.textContent = parts.join('; ');
});

// What "Learn the style" sends: the recorded takes, then the file pairs.
async function collectRecordings() {
  const out = [];
  for (const [index, take] of [...state.takes].sort((a, b) => a[0] - b[0])) {
    out.push({ wav: take.wav, text: take.text, name: `script-${String(index + 1).padStart(2, '0')}` });
  }
  for (const p of state.files) {
    out.push({ wav: await p.wav.arrayBuffer(), text: await p.txt.text(), name: p.name });
  }
  return out;
}

// ---------------------------------------------------------------- learning

async function bytesOf(x) {
  if (x instanceof Blob) return new Uint8Array(await x.arrayBuffer());
  if (x instanceof ArrayBuffer) return new Uint8Array(x);
  if (ArrayBuffer.isView(x)) return new Uint8Array(x.buffer, x.byteOffset, x.byteLength);
  throw new Error('a recording\'s wav must be an ArrayBuffer, a typed array or a Blob');
}

function base64(bytes) {
  let bin = '';
  for (let i = 0; i < bytes.length; i += 0x8000) {
    bin += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  }
  return btoa(bin);
}

const pct = (x) => (x === null || x === undefined ? '-' : `${x.toFixed(2)} %`);

function showResult(res) {
  const lines = [
    `"${res.name}": learned from ${res.sentences} sentence${res.sentences === 1 ? '' : 's'} in ${res.seconds.toFixed(1)} s`,
    `new sentences (held out, cross-validated${res.cv_pct === null ? '' : `, ${res.folds} folds`}) ${res.cv_pct === null ? '- (needs 2 sentences or more)' : pct(res.cv_pct)}, the recordings themselves ${pct(res.fit_pct)}`
    + ' (mean absolute deviation of the pitch)',
  ];
  for (const r of res.per_recording) {
    lines.push(r.skipped
      ? `  ${r.name}: skipped, it does not follow its transcript (${r.problems.join('; ')})`
      : `  ${r.name}: held out ${pct(r.cv_pct)}, fit ${pct(r.fit_pct)}${r.sentences > 1 ? ` (${r.sentences} sentences)` : ''}`);
  }
  if (res.advice) lines.push(`Note: ${res.advice}`);
  ui.result.textContent = lines.join('\n');
}

// Learns the style `name` from `recordings` ([{wav, text, name?}]); see the header.
async function learn(name, recordings, replace = false, voice = ui.voice.value || 'mei') {
  const started = performance.now();
  const tick = setInterval(() => {
    status(`learning "${name}" from ${recordings.length} recording${recordings.length === 1 ? '' : 's'} ... ${((performance.now() - started) / 1000).toFixed(0)} s`);
  }, 1000);
  ui.learn.disabled = true;
  try {
    status(`sending ${recordings.length} recording${recordings.length === 1 ? '' : 's'} ...`);
    const body = { voice, replace, recordings: [] };
    for (const r of recordings) {
      const item = { wav: base64(await bytesOf(r.wav)), text: r.text ?? '' };
      if (r.name) item.name = r.name;
      body.recordings.push(item);
    }
    const res = await fetch(`/api/styles/${encodeURIComponent(name)}`, {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify(body),
    });
    const data = await res.json().catch(() => ({ error: `${res.status} ${res.statusText}` }));
    if (!res.ok) {
      const err = new Error(data.error || `${res.status} ${res.statusText}`);
      err.status = res.status;
      state.last = { error: err.message, status: res.status };
      throw err;
    }
    clearInterval(tick);
    state.last = data;
    showResult(data);
    status(`learned "${data.name}": new sentences ${pct(data.cv_pct)} (cross-validated), the recordings ${pct(data.fit_pct)}; it is in the Style list`);
    window.dispatchEvent(new CustomEvent('omokage:styles', { detail: { name: data.name } }));
    return data;
  } catch (e) {
    clearInterval(tick);
    status(e.message, true);
    throw e;
  } finally {
    clearInterval(tick);
    ui.learn.disabled = false;
  }
}

ui.learn.addEventListener('click', async () => {
  try {
    const name = ui.name.value.trim();
    if (!name) throw new Error('give the style a name');
    if (state.recording) await stopRecording();
    const recordings = await collectRecordings();
    if (!recordings.length) throw new Error('record some sentences or add WAV + .txt files first');
    ui.result.textContent = '';
    await learn(name, recordings, ui.replace.checked);
  } catch (e) {
    status(e.message, true);
  }
});

async function start() {
  try {
    const res = await fetch('/api/script');
    const data = await res.json();
    if (!res.ok) throw new Error(data.error || res.statusText);
    state.script = data.sentences;
    showScript();
    state.ready = true;
  } catch (e) {
    status(`cannot load the reading list: ${e.message}`, true);
  }
}

start();
