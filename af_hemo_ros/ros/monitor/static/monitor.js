// The bedside monitor: one patient's ~/state (waveforms) and ~/beat (numerics) from the
// Foxglove server, and its ~/set_exercise / ~/set_heart_rate services for the controls.
import { FoxgloveConnection } from './foxglove.js';

const SWEEP_S = 8;              // one sweep across the trace [s of simulation time]
const GAP_S = 0.3;              // erase bar ahead of the sweep cursor [s]
const MEAN_BEATS = 10;          // the mean HR is 60 / mean RR over this many beats
const STATE_TYPE = 'af_hemo_msgs/msg/HemodynamicState';
const $ = (id) => document.getElementById(id);

const view = {
  conn: null, patient: null, userChose: false, subs: [], latestT: null, recentRr: [],
  traces: [...document.querySelectorAll('.trace')].map((el) => ({
    signal: el.dataset.signal, min: Number(el.dataset.min), max: Number(el.dataset.max),
    color: el.dataset.color, canvas: el.querySelector('canvas'), samples: [],
  })),
  counts: { state: 0, beat: 0 },
};
window.monitor = view;          // for tests and for curious users (console)

async function bridgeUrl() {
  const fromQuery = new URLSearchParams(location.search).get('ws');
  if (fromQuery) return fromQuery;
  try {
    const config = await (await fetch('config.json', { cache: 'no-store' })).json();
    if (config.bridge_url) return config.bridge_url;
    return `ws://${location.hostname}:${config.bridge_port}`;
  } catch (err) {
    return `ws://${location.hostname}:8765`;
  }
}

function patients() {
  const out = [];
  for (const ch of view.conn.channels.values()) {
    const m = ch.topic.match(/^(.*)\/state$/);
    if (m && ch.schemaName === STATE_TYPE) out.push(m[1]);
  }
  return out.sort();
}

function onChannels() {
  const list = patients();
  const select = $('patient-select');
  const current = [...select.options].map((o) => o.value).join('|');
  if (current !== list.join('|')) {
    select.replaceChildren(...list.map((p) => new Option(p, p)));
  }
  const preferred = list.includes('/virtual_patient') ? '/virtual_patient' : (list[0] ?? null);
  if (!list.includes(view.patient) || (!view.userChose && view.patient !== preferred)) {
    choose(preferred);
  } else if (view.subs.some((id) => id === null || !view.conn.isSubscribed(id))) {
    choose(view.patient);       // a topic was not advertised yet, or was re-advertised
  }
  select.value = view.patient ?? '';
}

function clearNumerics() {
  for (const id of ['hr-beat', 'hr-mean', 'hr-target', 'ppvn', 'sv', 'co', 'met', 'rhythm', 'bp-mean']) $(id).textContent = '--';
  $('bp').textContent = '--/--';
}

function choose(patient) {
  for (const id of view.subs) if (id !== null) view.conn.unsubscribe(id);
  view.subs = [];
  view.patient = patient;
  view.latestT = null;
  view.recentRr = [];
  for (const tr of view.traces) tr.samples = [];
  clearNumerics();
  if (!patient) return;
  view.subs = [view.conn.subscribe(`${patient}/state`, onState), view.conn.subscribe(`${patient}/beat`, onBeat)];
}

function onState(msg) {
  view.counts.state += 1;
  const t = msg.t_sim_s;
  if (view.latestT !== null && t < view.latestT) for (const tr of view.traces) tr.samples = [];
  view.latestT = t;
  for (const tr of view.traces) {
    tr.samples.push([t, msg[tr.signal]]);
    while (tr.samples.length && tr.samples[0][0] < t - SWEEP_S) tr.samples.shift();
  }
  $('met').textContent = msg.met.toFixed(1);
  $('rhythm').textContent = msg.rhythm;
  $('hr-target').textContent = msg.mean_heart_rate_bpm.toFixed(0);
  $('patient-time').textContent = `t = ${t.toFixed(1)} s`;
}

function onBeat(b) {
  view.counts.beat += 1;
  view.recentRr.push(b.rr_s);
  if (view.recentRr.length > MEAN_BEATS) view.recentRr.shift();
  const meanRr = view.recentRr.reduce((a, x) => a + x, 0) / view.recentRr.length;
  $('hr-beat').textContent = b.heart_rate_bpm.toFixed(0);
  $('hr-mean').textContent = (60 / meanRr).toFixed(0);
  $('bp').textContent = `${b.p_sas_syst.toFixed(0)}/${b.p_sas_dias.toFixed(0)}`;
  $('bp-mean').textContent = `(${b.p_sas_mean.toFixed(0)})`;
  $('ppvn').textContent = b.p_pvn_mean.toFixed(1);
  $('sv').textContent = b.sv.toFixed(0);
  $('co').textContent = b.co.toFixed(1);
}

function drawTrace(tr) {
  const canvas = tr.canvas;
  const dpr = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * dpr), h = Math.round(canvas.clientHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, w, h);
  const top = 22 * dpr, bottom = h - 6 * dpr;
  const y = (v) => bottom - (Math.min(Math.max(v, tr.min), tr.max) - tr.min) / (tr.max - tr.min) * (bottom - top);
  ctx.strokeStyle = '#1f1f1f';
  ctx.lineWidth = 1;
  ctx.fillStyle = '#777';
  ctx.font = `${11 * dpr}px sans-serif`;
  ctx.textAlign = 'right';
  for (const v of [tr.min, (tr.min + tr.max) / 2, tr.max]) {
    ctx.beginPath(); ctx.moveTo(0, y(v)); ctx.lineTo(w, y(v)); ctx.stroke();
    ctx.fillText(String(v), w - 4 * dpr, y(v) - 2 * dpr);
  }
  if (view.latestT === null || tr.samples.length < 2) return;
  const cursor = view.latestT % SWEEP_S;
  const sweepStart = view.latestT - cursor;
  const x = (t) => ((t % SWEEP_S) / SWEEP_S) * w;
  ctx.strokeStyle = tr.color;
  ctx.lineWidth = 2 * dpr;
  ctx.beginPath();
  let pen = false, lastX = -1;
  for (const [t, v] of tr.samples) {
    const px = x(t);
    const old = t < sweepStart;
    const hidden = old && (t % SWEEP_S) < cursor + GAP_S;      // the erase bar ahead of the cursor
    if (hidden || px < lastX) { pen = false; }
    if (!hidden) {
      if (pen) ctx.lineTo(px, y(v)); else ctx.moveTo(px, y(v));
      pen = true;
    }
    lastX = px;
  }
  ctx.stroke();
}

function frame() {
  for (const tr of view.traces) drawTrace(tr);
  requestAnimationFrame(frame);
}

function showResult(ok, text) {
  const el = $('control-result');
  el.className = `result ${ok ? 'ok' : 'refused'}`;
  el.textContent = `${ok ? '✓ accepted' : '✗ refused'}: ${text}`;
}

async function call(service, request) {
  if (!view.patient) { showResult(false, 'no patient selected'); return; }
  try {
    const response = await view.conn.callService(`${view.patient}/${service}`, request);
    showResult(response.success, response.message);
  } catch (err) {
    showResult(false, err.message);
  }
}

function setUp(url) {
  view.conn = new FoxgloveConnection(url, {
    onOpen: () => { $('connection').textContent = `connected ${url}`; $('connection').className = 'conn up'; },
    onClose: () => { $('connection').textContent = `disconnected ${url} (retrying)`; $('connection').className = 'conn down'; view.subs = []; },
    onChannels,
  });
  $('patient-select').addEventListener('change', (e) => { view.userChose = true; choose(e.target.value); });
  $('met-form').addEventListener('submit', (e) => {
    e.preventDefault();
    call('set_exercise', { met: Number($('met-input').value), ramp_s: 0 });
  });
  $('hr-form').addEventListener('submit', (e) => {
    e.preventDefault();
    call('set_heart_rate', { heart_rate_bpm: Number($('hr-input').value), ramp_s: 0, hold: false });
  });
  requestAnimationFrame(frame);
}

bridgeUrl().then(setUp);
