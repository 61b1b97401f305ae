// studio.js - the studio page: speak a text with the chosen person, voice and style.
//
// The server sends audio and the display plan of each sentence, never video; this page
// animates the head itself. The audio clock is the master: every animation frame reads
// AudioContext.currentTime (less the output latency the browser reports), finds the
// sentence playing and interpolates that sentence's plan at that instant. Sentences are
// fetched one after another and each is scheduled to start where the previous ends, so a
// long text starts playing when its first sentence is ready.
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

function base64Bytes(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out.buffer;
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
    const fetchOne = (s) => api('/api/speak', { text: s, ...options });
    let pending = fetchOne(sentences[0]);
    let end = 0;
    for (let k = 0; k < sentences.length; k++) {
      const speech = await pending;
      if (generation !== studio.generation) return null;
      if (k + 1 < sentences.length) pending = fetchOne(sentences[k + 1]);
      const buffer = await ctx.decodeAudioData(base64Bytes(speech.wav_base64));
      // A small margin for the scheduling; later sentences follow the previous at once
      // (or as soon as they are ready).
      const start = Math.max(end, ctx.currentTime + 0.1);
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

function fill(select, names, chosen) {
  select.replaceChildren(...names.map((n) => new Option(n, n, n === chosen, n === chosen)));
}

async function start() {
  try {
    studio.info = await api('/api/info');
    // `?person=NAME` in the address opens that person.
    const wanted = new URLSearchParams(location.search).get('person');
    const person = studio.info.people.includes(wanted) ? wanted : studio.info.people[0];
    fill($('person'), studio.info.people, person);
    fill($('voice'), studio.info.voices, 'mei');
    fill($('style'), studio.info.styles, 'default');
    await loadPerson(person);
    await openPoints(person);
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
  requestAnimationFrame(frame);
}

start();
