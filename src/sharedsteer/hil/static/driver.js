// The driver's first-person view (canvas 2D) and dashboard, and the keyboard/gamepad wheel.
// Geometry: a pinhole camera 1.5 m above the road at the vehicle's reference point, looking
// along its heading; the road polyline (every 2 m) comes once per run in the "scene" message.
"use strict";
const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const EYE_HEIGHT = 1.5, AHEAD = 160, NEAR = 0.8;
let scene = null, frame = null, normals = null, nearest = 0, audio = null;

function prepare(sc) {
  const x = sc.road.x, y = sc.road.y, n = x.length;
  normals = new Array(n);
  for (let i = 0; i < n; i++) {
    const a = Math.max(i - 1, 0), b = Math.min(i + 1, n - 1);
    const tx = x[b] - x[a], ty = y[b] - y[a], l = Math.hypot(tx, ty) || 1;
    normals[i] = [-ty / l, tx / l];  // to the left
  }
  nearest = 0;
  document.getElementById("label").textContent = sc.show_label ? sc.label : "";
  document.getElementById("engaged").style.display = sc.scheme === "autopilot" ? "flex" : "none";
}

function beep() {  // 3.2.6: monotone auditory alert
  try {
    audio = audio || new (window.AudioContext || window.webkitAudioContext)();
    const o = audio.createOscillator(), g = audio.createGain();
    o.frequency.value = 1000; g.gain.value = 0.25;
    o.connect(g); g.connect(audio.destination);
    o.start(); o.stop(audio.currentTime + 0.2);
  } catch (e) { /* no audio device */ }
  window.sharedsteer.beeps += 1;
}

function dashboard(f) {
  const el = document.getElementById("message");
  const m = f.hmi_message || "";
  el.textContent = m;
  el.className = m === "TAKE OVER CONTROL" ? "alert" : m === "LANE DEPARTURE" ? "warning" : m ? "info" : "";
  document.getElementById("engaged").className = f.automation_engaged ? "on" : "";
  document.getElementById("safe").style.display = f.safe_state ? "block" : "none";
  if (f.beep) beep();
}

function project(px, py, f, W, H) {
  const c = Math.cos(f.heading), s = Math.sin(f.heading);
  const dx = px - f.x, dy = py - f.y;
  const fwd = dx * c + dy * s, left = -dx * s + dy * c;
  if (fwd < NEAR) return null;
  const focal = 0.9 * W;
  return [W / 2 - focal * left / fwd, H * 0.42 + focal * EYE_HEIGHT / fwd, focal / fwd];
}

function quad(a, b, c, d, color) {
  if (!a || !b || !c || !d) return;
  ctx.fillStyle = color;
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.lineTo(c[0], c[1]); ctx.lineTo(d[0], d[1]);
  ctx.closePath(); ctx.fill();
}

function draw() {
  const W = canvas.width = canvas.clientWidth, H = canvas.height = canvas.clientHeight;
  const horizon = H * 0.42;
  ctx.fillStyle = "#8ec5ff"; ctx.fillRect(0, 0, W, horizon);
  ctx.fillStyle = "#6b8f47"; ctx.fillRect(0, horizon, W, H - horizon);
  if (!scene || !frame) return;
  const f = frame, rx = scene.road.x, ry = scene.road.y, n = rx.length;
  // nearest road sample, searched around the last one
  let best = Infinity, bi = nearest;
  for (let k = -20; k <= 60; k++) {
    let i = nearest + k;
    if (scene.road.closed) i = ((i % n) + n) % n; else if (i < 0 || i >= n) continue;
    const d = Math.hypot(rx[i] - f.x, ry[i] - f.y);
    if (d < best) { best = d; bi = i; }
  }
  if (best > 30) {  // lost track (a new run): full search
    for (let i = 0; i < n; i++) { const d = Math.hypot(rx[i] - f.x, ry[i] - f.y); if (d < best) { best = d; bi = i; } }
  }
  nearest = bi;
  const L = scene.road.left, R = scene.road.right, SH = scene.road.shoulder;
  const idx = [];
  for (let k = -3; k < AHEAD / 2; k++) {
    let i = bi + k;
    if (scene.road.closed) i = ((i % n) + n) % n; else if (i < 0 || i >= n) break;
    idx.push(i);
  }
  const pt = (i, off) => project(rx[i] + normals[i][0] * off, ry[i] + normals[i][1] * off, f, W, H);
  for (let j = idx.length - 2; j >= 0; j--) {  // far to near
    const i0 = idx[j], i1 = idx[j + 1];
    quad(pt(i0, R - SH), pt(i0, L + SH), pt(i1, L + SH), pt(i1, R - SH), "#2f5d28");   // shoulders
    quad(pt(i0, R), pt(i0, L), pt(i1, L), pt(i1, R), "#7a7a7a");                      // road
    quad(pt(i0, R), pt(i0, R + 0.15), pt(i1, R + 0.15), pt(i1, R), "#f2f2f2");        // edge lines
    quad(pt(i0, L - 0.15), pt(i0, L), pt(i1, L), pt(i1, L - 0.15), "#f2f2f2");
    if (i0 % 3 === 0) quad(pt(i0, -0.08), pt(i0, 0.08), pt(i1, 0.08), pt(i1, -0.08), "#ffffff");  // dashed centerline
  }
  // landmarks: posts every 24 m beside the shoulders (motion cues)
  for (let j = idx.length - 1; j >= 0; j--) {
    const i = idx[j];
    if (i % 12 !== 0) continue;
    for (const off of [L + SH + 2, R - SH - 2]) {
      const p = pt(i, off);
      if (!p) continue;
      ctx.fillStyle = "#5a3b1c"; ctx.fillRect(p[0] - 0.15 * p[2], p[1] - 3 * p[2], 0.3 * p[2], 3 * p[2]);
      ctx.fillStyle = "#2d6b2d"; ctx.beginPath(); ctx.arc(p[0], p[1] - 3.4 * p[2], 1.2 * p[2], 0, 2 * Math.PI); ctx.fill();
    }
  }
  // obstacles the driver can see
  const obs = (f.obstacles || []).map((o) => [o, project(o.x, o.y, f, W, H)]).filter((a) => a[1]);
  obs.sort((a, b) => a[1][2] - b[1][2]);
  for (const [o, p] of obs) {
    const w = 2 * o.radius * p[2], h = (o.kind === "cylinder" ? 0.5 : 1.5) * p[2];
    ctx.fillStyle = o.kind === "cylinder" ? "#e8731c" : "#b03a2e";
    ctx.fillRect(p[0] - w / 2, p[1] - h, w, h);
    ctx.fillStyle = "#ffb070";
    ctx.beginPath(); ctx.ellipse(p[0], p[1] - h, w / 2, Math.max(w * 0.08, 1), 0, 0, 2 * Math.PI); ctx.fill();
  }
  // the hood with the red centre notch
  ctx.fillStyle = "#4b5320";
  ctx.beginPath(); ctx.moveTo(0, H); ctx.lineTo(W * 0.08, H * 0.86); ctx.quadraticCurveTo(W / 2, H * 0.8, W * 0.92, H * 0.86);
  ctx.lineTo(W, H); ctx.closePath(); ctx.fill();
  ctx.fillStyle = "#e01010";
  ctx.beginPath(); ctx.moveTo(W / 2 - 10, H * 0.83); ctx.lineTo(W / 2 + 10, H * 0.83); ctx.lineTo(W / 2, H * 0.86);
  ctx.closePath(); ctx.fill();
  window.sharedsteer.frames += 1;
}

// keyboard / gamepad wheel: arrows or A/D steer (back to the centre when released), space = button
const keys = {};
let steer = 0, button = 0, lastSend = 0;
addEventListener("keydown", (e) => {
  if (e.target.tagName === "TEXTAREA" || e.target.tagName === "INPUT") return;
  keys[e.code] = true; if (e.code === "Space") e.preventDefault();
});
addEventListener("keyup", (e) => { keys[e.code] = false; });
function input(dt, link) {
  let target = 0, b = keys["Space"] ? 1 : 0, pad = false;
  if (keys["ArrowLeft"] || keys["KeyA"]) target += 1;
  if (keys["ArrowRight"] || keys["KeyD"]) target -= 1;
  const gp = navigator.getGamepads ? Array.from(navigator.getGamepads()).find((g) => g) : null;
  if (gp && Math.abs(gp.axes[0] || 0) > 0.05) { steer = -gp.axes[0]; pad = true; }
  if (gp && gp.buttons[0] && gp.buttons[0].pressed) b = 1;
  if (!pad) {
    const rate = target === 0 ? 2.0 : 1.2;
    const d = target - steer, step = rate * dt;
    steer += Math.abs(d) < step ? d : Math.sign(d) * step;
  }
  const now = performance.now();
  if (b !== button || now - lastSend > 20) {
    button = b; lastSend = now;
    link.send({ type: "input", steer: steer, button: button });
  }
}

// the survey of 3.2.7 (four five-point items and free text), shown when the session asks
const form = document.getElementById("survey");
for (const el of form.querySelectorAll(".item")) {
  for (let v = 1; v <= 5; v++) {
    const l = document.createElement("label");
    l.innerHTML = `<input type="radio" name="${el.dataset.item}" value="${v}"> ${v}`;
    el.appendChild(l);
  }
}
form.onsubmit = (e) => {
  e.preventDefault();
  const answers = {};
  for (const el of form.querySelectorAll(".item")) {
    const c = form.querySelector(`input[name="${el.dataset.item}"]:checked`);
    if (!c) { alert("Please rate: " + el.firstChild.textContent); return; }
    answers[el.dataset.item] = Number(c.value);
  }
  answers.comments = document.getElementById("comments").value;
  document.getElementById("survey-error").textContent = "";
  link.send({ type: "survey", answers: answers });
  // the form stays until the session has saved the answers (status leaves "survey"); a
  // refused answer comes back as an error shown in the form
  document.getElementById("survey-sent").textContent = "sent...";
};
const comments = document.getElementById("comments");
comments.oninput = () => {
  document.getElementById("comment-count").textContent = comments.value.length + " / " + comments.dataset.limit;
};
function surveyProblem(text) {
  document.getElementById("survey-sent").textContent = "";
  document.getElementById("survey-error").textContent = text || "";
}
function surveyDraft(draft) {  // answers kept from an earlier, unsaved attempt
  if (!draft) return;
  for (const [k, v] of Object.entries(draft)) {
    if (k === "comments") { if (!comments.value) comments.value = v; continue; }
    const el = form.querySelector(`input[name="${k}"][value="${v}"]`);
    if (el && !form.querySelector(`input[name="${k}"]:checked`)) el.checked = true;
  }
  comments.oninput();
}

const link = sharedsteerConnect((m) => {
  if (m.type === "scene") { scene = m; prepare(m); document.getElementById("wait").style.display = "none"; }
  else if (m.type === "frame") { frame = m; dashboard(m); }
  else if (m.type === "error") { if (m.request === "survey") surveyProblem(m.message); }
  else if (m.type === "status") {
    form.style.display = m.state === "survey" ? "block" : "none";
    if (m.state === "survey") { surveyDraft(m.draft); if (m.error) surveyProblem(m.error); }
    const w = document.getElementById("wait");
    w.style.display = m.state === "running" || m.state === "survey" ? "none" : "block";
    w.textContent = m.message || (m.state === "break" ? "break" : "waiting for the operator...");
  }
});
let last = performance.now();
function loop(t) { input((t - last) / 1000, link); last = t; draw(); requestAnimationFrame(loop); }
requestAnimationFrame(loop);
