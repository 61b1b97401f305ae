// studio.js - the studio page: speak a text with the chosen person, voice and style.
//
// The server sends audio and the display plan of each sentence, never video; this page
// animates the head itself. The audio clock is the master: every animation frame reads
// AudioContext.currentTime (less the output latency the browser reports), finds the
// sentence playing and interpolates that sentence's plan at that instant. Sentences are
// fetched one after another and each is scheduled to start where the previous ends, so a
// long text starts playing when its first sentence is ready.
//
// The pitch editor shows each sentence's moras (High/Low) under the model's F0 and keeps the
// user's edits (flipped moras, moved accent phrase boundaries, style sliders) as the JSON
// `omokage say --prosody` reads; speaking and exporting send them along.
//
// `window.omokage` exposes the state for tests and the curious: `speak(text)`, `stop()`,
// `segments` (each sentence's start and end on the audio clock, plan, phonemes) and
// `record` (per animation frame: audio time `t`, page time `wall`, sentence, time in the
// sentence `local`, the weights applied); each segment's `ready` is the audio time its
// speech arrived.

import { loadHead } from './head.js';

const $ = (id) => document.getElementById(id);

const MAX_RECORD = 50000;

const studio = {
  info: null,
  head: null,
  ctx: null,
  segments: [],
  record: [],
  sources: [],
  generation: 0,
  speak,
  stop,
  loadPerson,
};
window.omokage = studio;

function status(msg, error = false) {
  const el = $('status');
  el.textContent = msg;
  el.classList.toggle('error', error);
}

async function api(path, body) {
  const init = body === undefined ? {} : {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify(body),
  };
  const res = await fetch(path, init);
  const data = await res.json().catch(() => ({ error: `${res.status} ${res.statusText}` }));
  if (!res.ok) throw new Error(data.error || `${res.status} ${res.statusText}`);
  return data;
}

// One sentence from /api/speak.bin: a 4-byte little-endian header length, the JSON header
// (plan, phonemes, sample rate), then 16-bit little-endian PCM copied straight into an
// audio buffer (no base64, no WAV decoding).
async function speakOne(ctx, body) {
  const res = await fetch('/api/speak.bin', {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify(body),
  });
  if (!res.ok) {
    const data = await res.json().catch(() => ({}));
    throw new Error(data.error || `${res.status} ${res.statusText}`);
  }
  const bytes = await res.arrayBuffer();
  const view = new DataView(bytes);
  const length = view.getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(bytes, 4, length)));
  const offset = 4 + length;
  const count = Math.floor((bytes.byteLength - offset) / 2);
  const buffer = ctx.createBuffer(1, Math.max(count, 1), header.sample_rate_hz);
  const channel = buffer.getChannelData(0);
  for (let i = 0; i < count; i++) channel[i] = view.getInt16(offset + 2 * i, true) / 32768;
  return { ...header, buffer };
}

// The plan's weights and head pose at `t` seconds into its sentence (linear between
// frames; before the first and after the last frame, those frames).
function planAt(plan, t) {
  const frames = plan.frames;
  if (!frames.length) return { weights: {}, head: null };
  const fps = plan.fps || 25;
  const x = Math.min(Math.max(t * fps, 0), frames.length - 1);
  const i = Math.floor(x);
  const k = x - i;
  const a = frames[i];
  const b = frames[Math.min(i + 1, frames.length - 1)];
  const weights = {};
  for (const name of Object.keys(a.weights)) {
    weights[name] = a.weights[name] * (1 - k) + (b.weights[name] ?? 0) * k;
  }
  // The plan's pose fields are yaw_rad, pitch_rad, roll_rad.
  const head = {};
  for (const axis of ['yaw', 'pitch', 'roll']) {
    const key = `${axis}_rad`;
    head[axis] = (a.head?.[key] ?? 0) * (1 - k) + (b.head?.[key] ?? 0) * k;
  }
  return { weights, head };
}

// The audio clock: the instant being heard now, seconds.
function audioNow() {
  const ctx = studio.ctx;
  if (!ctx) return 0;
  return ctx.currentTime - (ctx.outputLatency || 0);
}

function frame() {
  requestAnimationFrame(frame);
  const head = studio.head;
  if (!head) return;
  const t = audioNow();
  const k = studio.segments.findIndex((s) => t >= s.start && t < s.end);
  // Silent: the mouth shape chosen to look at (rest unless another is picked).
  let weights = { [$('shape').value || 'rest']: 1 };
  let pose = { yaw: 0, pitch: 0, roll: 0 };
  if (k >= 0) {
    const seg = studio.segments[k];
    const at = planAt(seg.plan, t - seg.start);
    weights = at.weights;
    if (at.head) pose = at.head;
    if (studio.record.length < MAX_RECORD) {
      studio.record.push({
        t, wall: performance.now() / 1000, sentence: k, local: t - seg.start, weights,
      });
    }
  }
  // Idle frames (nothing changed, same canvas size) draw nothing: orbiting the head
  // renders on its own.
  const canvas = $('head');
  const key = JSON.stringify([weights, pose, canvas?.clientWidth, canvas?.clientHeight]);
  if (key === studio.lastFrame && head === studio.lastHead) return;
  studio.lastFrame = key;
  studio.lastHead = head;
  head.setWeights(weights);
  head.setPose(pose);
  head.render();
}

function stop() {
  studio.generation++;
  for (const s of studio.sources) {
    try { s.stop(); } catch (_) { /* already stopped */ }
  }
  studio.sources = [];
  studio.segments = [];
  $('speak').disabled = false;
}

// Speaks `text`; resolves when the last sentence has played, with the sentences' times.
async function speak(text) {
  stop();
  const generation = studio.generation;
  const ctx = studio.ctx ??= new AudioContext();
  await ctx.resume();
  const options = {
    voice: $('voice').value || 'mei',
    style: $('style').value || 'default',
    speed: Number($('speed').value) || 1,
  };
  $('speak').disabled = true;
  studio.record = [];
  try {
    status('reading the text ...');
    const { sentences } = await api('/api/sentences', { text, voice: options.voice });
    const prosody = pitch.edits;
    const fetchOne = (s) => speakOne(ctx, { text: s, ...options, prosody });
    let pending = fetchOne(sentences[0]);
    let end = 0;
    for (let k = 0; k < sentences.length; k++) {
      const speech = await pending;
      if (generation !== studio.generation) return null;
      if (k + 1 < sentences.length) pending = fetchOne(sentences[k + 1]);
      const { buffer } = speech;
      // A small margin for the scheduling (one or two audio render quanta and a frame);
      // later sentences follow the previous at once (or as soon as they are ready).
      const start = Math.max(end, ctx.currentTime + 0.04);
      const source = ctx.createBufferSource();
      source.buffer = buffer;
      source.connect(ctx.destination);
      source.start(start);
      studio.sources.push(source);
      end = start + buffer.duration;
      studio.segments.push({
        start,
        end,
        ready: ctx.currentTime,
        text: sentences[k],
        plan: speech.plan,
        phonemes: speech.phonemes,
      });
      status(`speaking: sentence ${k + 1} of ${sentences.length}`);
    }
    await new Promise((resolve) => {
      const check = () => (ctx.currentTime >= end || generation !== studio.generation
        ? resolve() : setTimeout(check, 50));
      check();
    });
    if (generation !== studio.generation) return null;
    status(`spoke ${sentences.length} sentence${sentences.length === 1 ? '' : 's'}`);
    return studio.segments.map((s) => ({
      start: s.start, end: s.end, ready: s.ready, text: s.text, phonemes: s.phonemes,
      anticipation_s: s.plan.anticipation_s,
    }));
  } catch (e) {
    status(e.message, true);
    throw e;
  } finally {
    if (generation === studio.generation) $('speak').disabled = false;
  }
}

// Downloads the whole text as `format` (wav, lab, plan, mp4) or the person's head (glb).
async function exportAs(format) {
  const person = $('person').value || 'generic';
  let blob;
  let name;
  status(`making the ${format} ...`);
  if (format === 'glb') {
    const res = await fetch(`/api/people/${encodeURIComponent(person)}/head.glb`);
    if (!res.ok) throw new Error((await res.json().catch(() => ({}))).error || res.statusText);
    blob = await res.blob();
    name = `${person}.glb`;
  } else {
    const res = await fetch('/api/export', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({
        text: $('text').value,
        voice: $('voice').value,
        style: $('style').value,
        speed: Number($('speed').value) || 1,
        person,
        format,
        prosody: pitch.edits,
      }),
    });
    if (!res.ok) throw new Error((await res.json().catch(() => ({}))).error || res.statusText);
    blob = await res.blob();
    name = { wav: 'omokage.wav', lab: 'omokage.lab', plan: 'omokage.plan.json', mp4: 'omokage.mp4' }[format];
  }
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 60000);
  status(`exported ${name} (${(blob.size / 1024).toFixed(0)} KB)`);
  return blob.size;
}
studio.exportAs = exportAs;

function bytesToBase64(bytes) {
  let bin = '';
  const u = new Uint8Array(bytes);
  for (let i = 0; i < u.length; i += 0x8000) bin += String.fromCharCode(...u.subarray(i, i + 0x8000));
  return btoa(bin);
}

// Makes a person from photos (ArrayBuffers or Files): the points are found on the server,
// the head fitted into the studio's folder, then shown. Resolves with the fit's messages.
async function makePerson(name, front, side = null, replace = false) {
  const read = async (x) => (x instanceof Blob ? x.arrayBuffer() : x);
  status(`finding the points and fitting ${name} ...`);
  const body = { front: bytesToBase64(await read(front)), replace };
  if (side) body.side = bytesToBase64(await read(side));
  const res = await api(`/api/people/${encodeURIComponent(name)}`, body);
  $('fit-log').textContent = res.messages.join('\n');
  studio.info = await api('/api/info');
  fill($('person'), studio.info.people, name);
  await loadPerson(name);
  await openPoints(name);
  return res.messages;
}
studio.makePerson = makePerson;

// ---------------------------------------------------------------- the points editor

const SVG = 'http://www.w3.org/2000/svg';
const editor = { person: null, files: {} };
studio.editor = editor;

function confidenceColour(c) {
  if (c === undefined) return '#3a7bd5';
  return c >= 0.7 ? '#2e9d4f' : c >= 0.4 ? '#e2b714' : '#d33a2c';
}

// Shows the saved points of `name`'s photos (hidden for a person without any).
async function openPoints(name) {
  editor.person = name;
  editor.files = {};
  for (const view of ['front', 'side']) {
    const res = await fetch(`/api/people/${encodeURIComponent(name)}/photos/${view}.points.json`);
    if (res.ok) editor.files[view] = await res.json();
  }
  const views = Object.keys(editor.files);
  $('points-panel').hidden = views.length === 0;
  if (!views.length) return;
  $('points-person').textContent = name;
  fill($('points-view'), views, views[0]);
  await showPoints(views[0]);
}
studio.openPoints = openPoints;

async function showPoints(view) {
  const file = editor.files[view];
  const img = $('points-photo');
  const photo = file.photo.split(/[\\/]/).pop();
  await new Promise((resolve, reject) => {
    img.onload = resolve;
    img.onerror = () => reject(new Error(`cannot show ${photo}`));
    img.src = `/api/people/${encodeURIComponent(editor.person)}/photos/${photo}?${Date.now()}`;
  });
  drawPoints();
}

function drawPoints() {
  const view = $('points-view').value;
  const file = editor.files[view];
  if (!file) return;
  const [w, h] = file.image_size;
  const svg = $('points-svg');
  svg.setAttribute('viewBox', `0 0 ${w} ${h}`);
  svg.setAttribute('preserveAspectRatio', 'none');
  const r = Math.max(w, h) / 160;
  svg.replaceChildren(...Object.entries(file.points).map(([name, [x, y]]) => {
    const c = document.createElementNS(SVG, 'circle');
    c.setAttribute('cx', x);
    c.setAttribute('cy', y);
    c.setAttribute('r', r);
    c.setAttribute('stroke-width', r / 4);
    c.setAttribute('fill', confidenceColour(file.confidence?.[name]));
    c.dataset.name = name;
    const title = document.createElementNS(SVG, 'title');
    const conf = file.confidence?.[name];
    title.textContent = conf === undefined ? name : `${name} (${conf.toFixed(2)})`;
    c.append(title);
    return c;
  }));
}

// Moves a point (photo pixels) and marks it as the user's (no confidence: it counts fully).
function movePoint(view, name, x, y) {
  const file = editor.files[view];
  file.points[name] = [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
  if (file.confidence) delete file.confidence[name];
  if ($('points-view').value === view) drawPoints();
}
studio.movePoint = movePoint;

// The photo around (x, y), magnified 4 times, beside the pointer.
function showLoupe(x, y, clientX, clientY) {
  const loupe = $('loupe');
  const img = $('points-photo');
  const file = editor.files[$('points-view').value];
  const scale = img.naturalWidth / file.image_size[0];
  const ctx = loupe.getContext('2d');
  const half = loupe.width / 8;
  ctx.imageSmoothingEnabled = false;
  ctx.clearRect(0, 0, loupe.width, loupe.height);
  ctx.drawImage(img, (x - half) * scale, (y - half) * scale, 2 * half * scale, 2 * half * scale,
    0, 0, loupe.width, loupe.height);
  ctx.strokeStyle = '#d33a2c';
  ctx.beginPath();
  ctx.moveTo(loupe.width / 2 - 10, loupe.height / 2);
  ctx.lineTo(loupe.width / 2 + 10, loupe.height / 2);
  ctx.moveTo(loupe.width / 2, loupe.height / 2 - 10);
  ctx.lineTo(loupe.width / 2, loupe.height / 2 + 10);
  ctx.stroke();
  const stage = $('points-stage').getBoundingClientRect();
  loupe.style.left = `${clientX - stage.left + 20}px`;
  loupe.style.top = `${clientY - stage.top - loupe.height - 20}px`;
  loupe.style.display = 'block';
}

function installPointDragging() {
  const svg = $('points-svg');
  let drag = null;
  const toPhoto = (e) => {
    const file = editor.files[$('points-view').value];
    const box = svg.getBoundingClientRect();
    return [
      ((e.clientX - box.left) / box.width) * file.image_size[0],
      ((e.clientY - box.top) / box.height) * file.image_size[1],
    ];
  };
  svg.addEventListener('pointerdown', (e) => {
    const name = e.target?.dataset?.name;
    if (!name) return;
    drag = { name, id: e.pointerId };
    svg.setPointerCapture(e.pointerId);
    const [x, y] = toPhoto(e);
    showLoupe(x, y, e.clientX, e.clientY);
  });
  svg.addEventListener('pointermove', (e) => {
    if (!drag || e.pointerId !== drag.id) return;
    const [x, y] = toPhoto(e);
    movePoint($('points-view').value, drag.name, x, y);
    showLoupe(x, y, e.clientX, e.clientY);
  });
  const end = () => { drag = null; $('loupe').style.display = 'none'; };
  svg.addEventListener('pointerup', end);
  svg.addEventListener('pointercancel', end);
}

// Fits the person again with the edited points (they win over detection point by point).
async function refit() {
  const name = editor.person;
  status(`fitting ${name} again ...`);
  const body = { replace: true, front_points: editor.files.front };
  if (editor.files.side) body.side_points = editor.files.side;
  const res = await api(`/api/people/${encodeURIComponent(name)}`, body);
  $('fit-log').textContent = res.messages.join('\n');
  await loadPerson(name);
  await openPoints(name);
  return res.messages;
}
studio.refit = refit;

async function loadPerson(name) {
  status(`loading ${name} ...`);
  const old = studio.head;
  studio.head = await loadHead($('head'), `/api/people/${encodeURIComponent(name)}/head.glb`, {
    background: [0.925, 0.933, 0.945],
  });
  if (old) old.dispose();
  const shapes = studio.head.targetNames.filter((n) => n !== 'blink');
  fill($('shape'), shapes, shapes.includes($('shape').value) ? $('shape').value : 'rest');
  status(`${name} is ready`);
}

// ---------------------------------------------------------------- the pitch editor

// The sliders: [part of the style, field, label].
const SLIDERS = [
  ['speaker', 'base_f0_hz', 'Base F0'],
  ['speaker', 'rise_force', 'Rise force'],
  ['speaker', 'fall_force', 'Fall force'],
  ['nonlinguistic', 'phrase_start', 'Phrase start'],
  ['nonlinguistic', 'declination_per_s', 'Declination'],
  ['nonlinguistic', 'accent_phrase_reset', 'Accent phrase reset'],
  ['nonlinguistic', 'final_lowering', 'Final lowering'],
  ['nonlinguistic', 'question_rise', 'Question rise'],
];
const STORE = 'omokage.prosody';

// `edits`: the prosody JSON; `view`: the server's last answer for the text; `generation`
// numbers requests so a slow answer never overwrites a newer one.
const pitch = { edits: { omokage_prosody: 1, sentences: [] }, view: null, generation: 0, busy: null };
studio.pitch = pitch;

function keepEdits() {
  pitch.edits.text = $('text').value;
  try { localStorage.setItem(STORE, JSON.stringify(pitch.edits)); } catch (_) { /* private mode */ }
}

// Asks the server for the text's pitch view with the edits (and a regrouping, if given),
// then draws it. Resolves with the view.
async function refreshPitch(regroup = null) {
  const generation = ++pitch.generation;
  const body = {
    text: $('text').value,
    voice: $('voice').value || 'mei',
    style: $('style').value || 'default',
    speed: Number($('speed').value) || 1,
    prosody: pitch.edits,
  };
  if (regroup) body.regroup = regroup;
  const work = api('/api/prosody', body).then((view) => {
    if (generation !== pitch.generation) return pitch.busy;
    pitch.view = view;
    if (regroup) {
      // The regrouped sentence's phrases and tones become its edit.
      const s = view.sentences[regroup.sentence];
      setSentenceEdit(s.text, { phrase_starts: s.phrase_starts, tones: s.tones });
    }
    drawPitch();
    return view;
  });
  pitch.busy = work;
  return work;
}
studio.refreshPitch = refreshPitch;

function setSentenceEdit(text, edit) {
  const list = pitch.edits.sentences;
  const k = list.findIndex((e) => e.text === text);
  const entry = { text, ...edit };
  if (k >= 0) list[k] = entry; else list.push(entry);
  keepEdits();
}

// Flips mora `m` of sentence `k` (High <-> Low).
async function flipMora(k, m) {
  const s = pitch.view.sentences[k];
  const tones = [...s.tones];
  tones[m] = tones[m] === 'H' ? 'L' : 'H';
  setSentenceEdit(s.text, { phrase_starts: s.phrase_starts, tones: tones.join('') });
  await refreshPitch();
  await afterEdit(k);
}
studio.flipMora = flipMora;

// Adds an accent phrase boundary before mora `m` of sentence `k`, or removes it.
async function toggleBoundary(k, m) {
  const s = pitch.view.sentences[k];
  if (m <= 0 || m >= s.moras.length || s.fixed_starts.includes(m)) return;
  const starts = s.phrase_starts.includes(m)
    ? s.phrase_starts.filter((x) => x !== m)
    : [...s.phrase_starts, m].sort((a, b) => a - b);
  // The current tones first, so the phrases that stay keep any flipped mora.
  setSentenceEdit(s.text, { phrase_starts: s.phrase_starts, tones: s.tones });
  await refreshPitch({ sentence: k, phrase_starts: starts });
  await afterEdit(k);
}
studio.toggleBoundary = toggleBoundary;

// Sets one style field (the edited style replaces the chosen one until reset).
async function setStyleField(part, field, value, play = true) {
  const style = pitch.edits.style ?? structuredClone(pitch.view.style);
  style[part][field] = value;
  pitch.edits.style = style;
  keepEdits();
  await refreshPitch();
  if (play) await afterEdit(0);
}
studio.setStyleField = setStyleField;

async function afterEdit(k) {
  if (!$('pitch-play').checked) return;
  const s = pitch.view?.sentences[k];
  if (s) await speak(s.text).catch(() => {});
}

function resetPitch() {
  pitch.edits = { omokage_prosody: 1, sentences: [] };
  keepEdits();
  return refreshPitch();
}
studio.resetPitch = resetPitch;

// The edits as the file `omokage say --prosody` reads.
function prosodyJson() {
  keepEdits();
  return JSON.stringify(pitch.edits, null, 2);
}
studio.prosodyJson = prosodyJson;

function drawPitch() {
  const box = $('pitch-sentences');
  const view = pitch.view;
  if (!view) { box.replaceChildren(); return; }
  const rows = view.sentences.map((s, k) => sentenceSvg(s, k));
  if (view.total_sentences > view.sentences.length) {
    const more = document.createElement('span');
    more.className = 'hint';
    more.textContent = `the first ${view.sentences.length} of ${view.total_sentences} sentences are shown (all are spoken)`;
    rows.push(more);
  }
  box.replaceChildren(...rows);
  drawSliders();
}

function svgEl(name, attrs, text) {
  const el = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (text !== undefined) el.textContent = text;
  return el;
}

// One sentence: F0 curve (log scale) above, the moras in a High and a Low row below.
function sentenceSvg(s, k) {
  // As wide as the panel (a long sentence scrolls), at least 200 px per second.
  const left = 40;
  const room = ($('pitch-sentences').clientWidth || 800) - left - 10;
  const pxPerS = Math.max(200, room / Math.max(s.duration_s, 0.1));
  const width = left + s.duration_s * pxPerS + 10;
  const [top, bottom] = [8, 96];
  const [hRow, lRow, rowH] = [106, 136, 24];
  const svg = svgEl('svg', { width, height: 168, viewBox: `0 0 ${width} 168` });
  svg.dataset.sentence = k;
  const x = (t) => left + t * pxPerS;
  const voiced = s.f0_hz.filter((f) => f > 0);
  const lo = Math.log(Math.min(...voiced, 1e9) * 0.92);
  const hi = Math.log(Math.max(...voiced, 1) * 1.08);
  const y = (f) => bottom - ((Math.log(f) - lo) / Math.max(hi - lo, 1e-6)) * (bottom - top);
  for (const f of [Math.exp(lo + 0.04), Math.exp(hi - 0.04)]) {
    svg.append(svgEl('text', { x: 2, y: y(f) + 4, 'font-size': 10, fill: '#888' }, `${Math.round(f)}`));
  }
  // The F0 curve, broken where unvoiced.
  let d = '';
  let pen = false;
  s.f0_hz.forEach((f, i) => {
    if (f > 0) {
      d += `${pen ? 'L' : 'M'}${x(i * s.frame_s).toFixed(1)},${y(f).toFixed(1)}`;
      pen = true;
    } else pen = false;
  });
  svg.append(svgEl('path', { d, fill: 'none', stroke: '#2d3142', 'stroke-width': 2, class: 'f0' }));
  // Phrase starts.
  for (const m of s.phrase_starts) {
    const fixed = s.fixed_starts.includes(m);
    svg.append(svgEl('line', {
      x1: x(s.moras[m].start_s), x2: x(s.moras[m].start_s), y1: top, y2: lRow + rowH,
      stroke: fixed ? '#bbb' : '#ef8354', 'stroke-width': fixed ? 1 : 2,
      'stroke-dasharray': fixed ? '' : '4 3',
    }));
  }
  s.moras.forEach((mora, m) => {
    const high = mora.tone === 'H';
    const g = svgEl('g', { class: 'mora' });
    g.dataset.sentence = k;
    g.dataset.mora = m;
    const [x0, x1] = [x(mora.start_s) + 1, x(mora.end_s) - 1];
    g.append(svgEl('rect', {
      x: x0, y: high ? hRow : lRow, width: Math.max(x1 - x0, 4), height: rowH, rx: 4,
      fill: high ? '#ef8354' : '#4f5d75',
    }));
    g.append(svgEl('text', {
      x: (x0 + x1) / 2, y: (high ? hRow : lRow) + 17, 'text-anchor': 'middle',
      'font-size': 14, fill: '#fff', 'pointer-events': 'none',
    }, mora.kana.replace('’', '')));
    g.append(svgEl('title', {}, `${mora.kana} ${high ? 'High' : 'Low'}: click to flip`));
    g.addEventListener('click', () => flipMora(k, m).catch((e) => status(e.message, true)));
    svg.append(g);
    if (m > 0 && !s.fixed_starts.includes(m)) {
      const gap = svgEl('rect', {
        class: 'gap', x: x(mora.start_s) - 5, y: hRow - 4, width: 10, height: 2 * rowH + 14,
      });
      gap.dataset.sentence = k;
      gap.dataset.gap = m;
      gap.append(svgEl('title', {}, s.phrase_starts.includes(m) ? 'join the accent phrases' : 'start an accent phrase here'));
      gap.addEventListener('click', () => toggleBoundary(k, m).catch((e) => status(e.message, true)));
      svg.append(gap);
    }
  });
  return svg;
}

function drawSliders() {
  const view = pitch.view;
  const box = $('pitch-sliders');
  if (box.dataset.style === JSON.stringify(view.style)) return;
  box.dataset.style = JSON.stringify(view.style);
  box.replaceChildren(...SLIDERS.map(([part, field, text]) => {
    const bound = view.bounds[part].find((b) => b.field === field);
    const value = view.style[part][field];
    let [min, max] = [bound.min, bound.max];
    // The base F0 moves within an octave of its value.
    if (field === 'base_f0_hz') [min, max] = [Math.max(min, value / 2), Math.min(max, value * 2)];
    const label = document.createElement('label');
    const shown = document.createElement('span');
    // Hz in whole hertz, the log-Hz fields to a thousandth.
    const format = (v) => `${text}: ${v.toFixed(bound.unit === 'Hz' ? 0 : 3)} ${bound.unit}`;
    shown.textContent = format(value);
    const input = document.createElement('input');
    Object.assign(input, { type: 'range', min, max, step: (max - min) / 200, value });
    input.dataset.field = field;
    input.addEventListener('input', () => {
      shown.textContent = format(Number(input.value));
      clearTimeout(input.timer);
      input.timer = setTimeout(() => setStyleField(part, field, Number(input.value), false)
        .catch((e) => status(e.message, true)), 120);
    });
    input.addEventListener('change', () => {
      clearTimeout(input.timer);
      setStyleField(part, field, Number(input.value)).catch((e) => status(e.message, true));
    });
    label.append(shown, input);
    return label;
  }));
}

function installPitchEditor() {
  try {
    const saved = JSON.parse(localStorage.getItem(STORE) || 'null');
    if (saved?.omokage_prosody === 1) {
      pitch.edits = saved;
      if (saved.text) $('text').value = saved.text;
    }
  } catch (_) { /* nothing saved */ }
  let timer = null;
  $('text').addEventListener('input', () => {
    clearTimeout(timer);
    timer = setTimeout(() => { keepEdits(); refreshPitch().catch((e) => status(e.message, true)); }, 500);
  });
  for (const id of ['voice', 'speed']) {
    $(id).addEventListener('change', () => refreshPitch().catch((e) => status(e.message, true)));
  }
  // Choosing a style drops the edited one.
  $('style').addEventListener('change', () => {
    delete pitch.edits.style;
    keepEdits();
    refreshPitch().catch((e) => status(e.message, true));
  });
  $('pitch-reset').addEventListener('click', () => resetPitch().catch((e) => status(e.message, true)));
  $('pitch-save').addEventListener('click', () => {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(new Blob([prosodyJson()], { type: 'application/json' }));
    a.download = 'omokage.prosody.json';
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 60000);
    status('saved the edits: speak them with omokage say --prosody omokage.prosody.json -o out.wav');
  });
  $('pitch-open').addEventListener('change', async () => {
    const file = $('pitch-open').files[0];
    if (!file) return;
    try {
      const edits = JSON.parse(await file.text());
      if (edits?.omokage_prosody !== 1) throw new Error(`${file.name} is not an omokage prosody file`);
      pitch.edits = { sentences: [], ...edits };
      if (edits.text) $('text').value = edits.text;
      keepEdits();
      await refreshPitch();
    } catch (e) {
      status(e.message, true);
    }
  });
}

function fill(select, names, chosen) {
  select.replaceChildren(...names.map((n) => new Option(n, n, n === chosen, n === chosen)));
}

async function start() {
  // Made now, so the first Speak pays only for resume() (browsers keep it suspended until
  // the user's first gesture).
  studio.ctx = new AudioContext();
  try {
    studio.info = await api('/api/info');
    // `?person=NAME` in the address opens that person.
    const wanted = new URLSearchParams(location.search).get('person');
    const person = studio.info.people.includes(wanted) ? wanted : studio.info.people[0];
    fill($('person'), studio.info.people, person);
    fill($('voice'), studio.info.voices, 'mei');
    fill($('style'), studio.info.styles, 'default');
    installPitchEditor();
    await loadPerson(person);
    await openPoints(person);
    await refreshPitch().catch((e) => status(e.message, true));
    studio.ready = true;
  } catch (e) {
    status(e.message, true);
    return;
  }
  $('person').addEventListener('change', () => {
    const name = $('person').value;
    loadPerson(name).then(() => openPoints(name)).catch((e) => status(e.message, true));
  });
  $('points-view').addEventListener('change', () => showPoints($('points-view').value).catch((e) => status(e.message, true)));
  $('refit').addEventListener('click', () => refit().catch((e) => { $('fit-log').textContent = e.message; status(e.message, true); }));
  installPointDragging();
  $('speak').addEventListener('click', () => speak($('text').value).catch(() => {}));
  $('stop').addEventListener('click', () => { stop(); status('stopped'); });
  $('make').addEventListener('click', () => {
    const name = $('new-name').value.trim();
    const front = $('new-front').files[0];
    if (!name || !front) {
      status('give a name and a front photo', true);
      return;
    }
    makePerson(name, front, $('new-side').files[0] || null, true)
      .catch((e) => { $('fit-log').textContent = e.message; status(e.message, true); });
  });
  for (const button of document.querySelectorAll('[data-export]')) {
    button.addEventListener('click', () => exportAs(button.dataset.export).catch((e) => status(e.message, true)));
  }
  // The style page announces a new style: list it and choose it.
  window.addEventListener('omokage:styles', (e) => {
    api('/api/info').then((info) => {
      studio.info = info;
      fill($('style'), info.styles, e.detail?.name ?? $('style').value);
    }).catch((err) => status(err.message, true));
  });
  requestAnimationFrame(frame);
}

start();
