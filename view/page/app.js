// crane-view's page: draws what /ws sends (docs/view.md). Read-only: it never sends anything
// but the WebSocket's own close. What it has drawn is also written to <body data-…> so that a
// test (tests/view/view_page_test.py) reads the page as an operator sees it.
"use strict";

const $ = (id) => document.getElementById(id);
const body = document.body;
let frameImage = null;  // the newest colour frame, decoded
let depthImage = null;
let state = null;       // the newest state message
let framesDrawn = 0;

// How long after a moment something was on screen, p50/p95 of the last 100, written to
// <body data-NAME-p50-ms/-p95-ms> (bench/view_bench.py reads them). Same host: Date.now() and the
// daemons' wall clocks are one clock.
class Delays {
  constructor(name) {
    this.name = name;
    this.ms = [];
  }

  since(wall_s) {
    this.ms.push(Date.now() - wall_s * 1000);
    if (this.ms.length > 100) this.ms.shift();
    const sorted = this.ms.slice().sort((a, b) => a - b);
    body.dataset[this.name + "P50Ms"] = sorted[Math.floor(sorted.length / 2)].toFixed(1);
    body.dataset[this.name + "P95Ms"] = sorted[Math.floor(sorted.length * 0.95)].toFixed(1);
  }
}
const sinceStamp = new Delays("frameDelay");         // from the frame's stamp (the camera's exposure)
const sinceViewFrame = new Delays("viewFrameDelay");  // from crane-view taking the frame from DDS
const sinceViewReply = new Delays("viewReplyDelay");  // from crane-view taking a detection reply
let lastReplyTimed = null;
// What a (re)connected page gets first is what crane-view already had, maybe long ago: not timed.
let firstFrame = true;
let firstState = true;

function fmt(x, digits = 1) {
  return x === null || x === undefined || Number.isNaN(x) ? "–" : Number(x).toFixed(digits);
}

function rows(table, entries) {
  table.replaceChildren(...entries.map(([k, v, cls]) => {
    const tr = document.createElement("tr");
    const a = document.createElement("td");
    const b = document.createElement("td");
    a.textContent = k;
    b.textContent = v;
    if (cls) b.className = cls;
    tr.append(a, b);
    return tr;
  }));
}

// A grasp rectangle as the paper draws it: the two jaw plates (at ±w/2 along the closing
// direction, h long) red, the other two sides blue. θ is counter-clockwise on screen.
function drawGrasp(ctx, c, style) {
  const t = c.theta_deg * Math.PI / 180;
  const d = [Math.cos(t), -Math.sin(t)];
  const p = [Math.sin(t), Math.cos(t)];
  const corner = (a, b) => [c.x + d[0] * a * c.w / 2 + p[0] * b * c.h / 2,
                            c.y + d[1] * a * c.w / 2 + p[1] * b * c.h / 2];
  const edge = (from, to, colour, width) => {
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.beginPath();
    ctx.moveTo(...from);
    ctx.lineTo(...to);
    ctx.stroke();
  };
  ctx.setLineDash(style.dash);
  edge(corner(1, -1), corner(1, 1), style.jaw, style.width + 1);
  edge(corner(-1, -1), corner(-1, 1), style.jaw, style.width + 1);
  edge(corner(-1, 1), corner(1, 1), style.side, style.width);
  edge(corner(-1, -1), corner(1, -1), style.side, style.width);
  ctx.setLineDash([]);
  if (style.label) {
    ctx.fillStyle = style.side;
    ctx.font = "11px sans-serif";
    ctx.fillText(style.label, c.x + 4, c.y - 4);
  }
}

// A run-length mask (background first) tinted onto the image.
function drawMask(ctx, mask, rgba) {
  const image = ctx.getImageData(0, 0, mask.width, mask.height);
  let at = 0;
  mask.rle.forEach((run, i) => {
    if (i % 2 === 1) {
      for (let k = at; k < at + run; ++k) {
        const o = 4 * k;
        for (let j = 0; j < 3; ++j) image.data[o + j] = (image.data[o + j] + rgba[j]) / 2;
      }
    }
    at += run;
  });
  ctx.putImageData(image, 0, 0);
}

function drawCamera() {
  const canvas = $("rgb");
  const ctx = canvas.getContext("2d");
  if (frameImage) {
    canvas.width = frameImage.width;
    canvas.height = frameImage.height;
    ctx.drawImage(frameImage, 0, 0);
  } else {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
  }
  const det = state && state.detection;
  let drawn = 0;
  if (det) {
    det.candidates.forEach((c, i) => {
      if (c.mask && c.mask.width === canvas.width) {
        drawMask(ctx, c.mask, i === det.chosen ? [255, 209, 102] : [80, 160, 255]);
      }
    });
    det.candidates.forEach((c, i) => {
      if (i === det.chosen) return;
      drawGrasp(ctx, c, c.passed
        ? {jaw: "#ff4040", side: "#4090ff", width: 1.5, dash: [], label: `${i} ${fmt(c.score, 2)}`}
        : {jaw: "#a05050", side: "#707070", width: 1, dash: [4, 3], label: `${i}`});
      ++drawn;
    });
    if (det.chosen !== null && det.candidates[det.chosen]) {
      drawGrasp(ctx, det.candidates[det.chosen],
                {jaw: "#ffd166", side: "#ffd166", width: 3, dash: [],
                 label: `chosen ${det.chosen} ${fmt(det.candidates[det.chosen].score, 2)}`});
      ++drawn;
    }
    $("detection-info").textContent =
      `reply ${det.seq}: ${det.status}${det.message ? " (" + det.message + ")" : ""}, ` +
      `${det.candidates.length} candidates, pipeline ${fmt(det.pipeline_ms)} ms`;
    body.dataset.replySeq = det.seq;
    body.dataset.replyFrameStamp = det.frame_stamp_s;
    body.dataset.chosen = det.chosen === null ? "" : det.chosen;
  }
  body.dataset.graspsDrawn = drawn;
}

function drawDepth() {
  const canvas = $("depth");
  const ctx = canvas.getContext("2d");
  if (depthImage) ctx.drawImage(depthImage, 0, 0, canvas.width, canvas.height);
}

// Top view (x forward up the page… drawn with x to the right, y up) and side view (radial
// distance from the slew axis against height), both in metres, fitted to the canvas.
function drawCrane() {
  const crane = state && state.crane;
  const cell = state && state.cell;
  for (const [id, project] of [["top", (p) => [p[0], p[1]]],
                               ["side", (p) => [Math.hypot(p[0], p[1]), p[2]]]]) {
    const canvas = $(id);
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const scale = id === "top" ? canvas.height / 4.2 : canvas.height / 2.2;
    const origin = id === "top" ? [canvas.width / 2, canvas.height / 2] : [20, canvas.height - 15];
    const px = (p) => { const [a, b] = project(p); return [origin[0] + a * scale, origin[1] - b * scale]; };
    const line = (points, colour, width) => {
      ctx.strokeStyle = colour;
      ctx.lineWidth = width;
      ctx.beginPath();
      points.forEach((p, i) => (i ? ctx.lineTo(...px(p)) : ctx.moveTo(...px(p))));
      ctx.stroke();
    };
    ctx.strokeStyle = "#333";
    ctx.beginPath();
    ctx.moveTo(0, px([0, 0, 0])[1]);
    ctx.lineTo(canvas.width, px([0, 0, 0])[1]);
    ctx.stroke();
    if (cell) {
      const c = cell.container;
      const s = cell.container_size;
      const yaw = cell.container_yaw;
      const corners = [[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]].map(([a, b]) => [
        c[0] + Math.cos(yaw) * a * s[0] / 2 - Math.sin(yaw) * b * s[1] / 2,
        c[1] + Math.sin(yaw) * a * s[0] / 2 + Math.cos(yaw) * b * s[1] / 2, c[2]]);
      line(corners, "#4a7", 1.5);
      if (id === "side") line([[0, 0, cell.safe_height], [3, 0, cell.safe_height]], "#554", 1);
    }
    if (!crane) continue;
    const q = crane.points;
    if (crane.waypoints.length) {
      line(crane.waypoints.map((w) => w.p), "#ffd16688", 1);
      crane.waypoints.forEach((w) => { const [x, y] = px(w.p); ctx.fillStyle = "#ffd166"; ctx.fillRect(x - 2, y - 2, 4, 4); });
    }
    line([q.foot, q.column, q.boom_pivot, q.jib_pivot, q.tip], "#e8e8e8", 3);
    line([q.tip, q.grapple], "#9aa0a6", 1);
    line(q.jaws, "#ff6b6b", 2);
  }
  if (crane) {
    $("crane-state").textContent = `${crane.state}, slew ${fmt(crane.measured[0] * 180 / Math.PI)}°`;
    body.dataset.craneStamp = crane.stamp_s;
    body.dataset.slew = crane.measured[0];
    body.dataset.grappleZ = crane.points.grapple[2];
  }
}

function drawStatus() {
  const crane = state && state.crane;
  if (crane) {
    const plc = crane.plc;
    const healthy = plc.link === "active" || plc.link === "inactive";
    rows($("plc"), [
      ["link", plc.link, healthy ? "good" : "bad"],
      ["cycle rate", plc.cycle_hz === null ? "–" : `${fmt(plc.cycle_hz)} Hz`],
      ["missed cycles", plc.missed, plc.missed ? "warn" : ""],
      ["timeouts", plc.timeouts, plc.timeouts ? "warn" : ""],
      ["reconnects", plc.reconnects, plc.reconnects ? "warn" : ""],
      ["watchdog", plc.status_bits.includes("watchdog_tripped") ? "tripped" : "ok",
       plc.status_bits.includes("watchdog_tripped") ? "bad" : "good"],
      ["status", plc.status_bits.join(", ") || "–"],
    ]);
    body.dataset.plcLink = plc.link;
  }
  const g = state && state.graspd;
  if (g) {
    rows($("graspd"), [
      ["state", g.state, g.state === "serving" ? "good" : "warn"],
      ["queue", g.queued],
      ["requests", `${g.requests} (${g.errors} errors)`],
      ["last pipeline", `${fmt(g.last_pipeline_ms)} ms`],
      ["model", g.model_id],
    ]);
    const canvas = $("latency");
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const h = g.pipeline_ms_history;
    const top = Math.max(100, ...h);
    ctx.strokeStyle = "#7bd88f";
    ctx.beginPath();
    h.forEach((v, i) => {
      const x = canvas.width - (h.length - 1 - i) * (canvas.width / 120);
      const y = canvas.height - 2 - (v / top) * (canvas.height - 14);
      i ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
    });
    ctx.stroke();
    ctx.fillStyle = "#9aa0a6";
    ctx.font = "10px sans-serif";
    ctx.fillText(`${fmt(top, 0)} ms`, 2, 10);
  }
  const t = state && state.table;
  if (t) {
    rows($("table3"), [
      ["attempts", t.attempts],
      ["successes", t.successes, "good"],
      ["inaccurate detection", t.inaccurate_detection],
      ["physical failure", t.physical_failure],
      ["success rate", t.attempts ? fmt(t.successes / t.attempts, 3) : "–"],
      ["logs left", t.logs_left === null ? "–" : t.logs_left],
    ]);
    body.dataset.attempts = t.attempts;
  }
}

function drawLists() {
  const det = state && state.detection;
  const list = $("candidates");
  list.replaceChildren(...(det ? det.candidates : []).map((c, i) => {
    const li = document.createElement("li");
    li.textContent = `${fmt(c.score, 2)}` + (c.passed ? "" : ` refused: ${c.rejection}`) +
                     (i === det.chosen ? "  ← chosen" : "");
    li.className = i === det.chosen ? "chosen" : (c.passed ? "" : "refused");
    return li;
  }));
  $("events").replaceChildren(...(state ? state.events : []).slice().reverse().map((e) => {
    const li = document.createElement("li");
    li.textContent = `attempt ${e.attempt} ${e.phase}${e.outcome ? ": " + e.outcome : ""}`;
    return li;
  }));
}

function draw() {
  drawCamera();
  drawDepth();
  drawCrane();
  drawStatus();
  drawLists();
}

function decode(url) {
  return new Promise((resolve) => {
    const image = new Image();
    image.onload = () => resolve(image);
    image.onerror = () => resolve(null);
    image.src = url;
  });
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => {
    firstFrame = true;
    firstState = true;
    $("link").textContent = "live";
    $("link").className = "good";
    body.dataset.connected = "true";
  };
  ws.onclose = () => {
    $("link").textContent = "not connected (retrying)";
    $("link").className = "bad";
    body.dataset.connected = "false";
    setTimeout(connect, 1000);
  };
  ws.onmessage = async (event) => {
    const message = JSON.parse(event.data);
    if (message.type === "frame") {
      const [rgb, depth] = await Promise.all([decode(message.rgb),
                                              message.depth ? decode(message.depth) : null]);
      if (rgb) frameImage = rgb;
      if (depth) depthImage = depth;
      $("frame-info").textContent = `${message.frame_id}, stamp ${fmt(message.stamp_s, 2)}`;
      body.dataset.frameStamp = message.stamp_s;
      body.dataset.framesDrawn = ++framesDrawn;
    } else if (message.type === "state") {
      state = message;
      body.dataset.version = message.version;
    }
    draw();
    if (message.type === "frame") {
      if (!firstFrame) {
        sinceStamp.since(message.stamp_s);
        sinceViewFrame.since(message.received_s);
      }
      firstFrame = false;
    } else if (state.detection) {
      const reply = `${state.detection.guid}/${state.detection.seq}`;
      if (reply !== lastReplyTimed && !firstState) sinceViewReply.since(state.detection.received_s);
      lastReplyTimed = reply;
      firstState = false;
    } else {
      firstState = false;
    }
  };
}

connect();
