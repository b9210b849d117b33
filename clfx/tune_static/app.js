// clfx tune: the controls come from /api/schema (GraphicsSettings' own metadata); changes go over the
// WebSocket, renders come back as image URLs. No build step: plain browser JavaScript.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { schema: null, settings: {}, ws: null, version: -1, fullVersion: -1, preview: false, zoom: 0,
                pan: [0, 0], t0: null,
                lastLatencyMs: null, renders: 0, view: "output", lastError: "" };
window.clfx = state;  // for tests and the curious

const idOf = (name) => "ctl-" + name.replace(/\./g, "__");

// the session's token lives in this page only: read from its URL, sent as a header on every request and as the
// WebSocket's first message; never in a cookie, which every other port of this host would receive
const TOKEN = new URLSearchParams(location.search).get("token") || "";

function api(path, options = {}) {
  return fetch(path, { ...options, headers: { ...(options.headers || {}), "X-Clfx-Token": TOKEN },
                       credentials: "omit", cache: "no-store" });
}

function send(msg) {
  if (state.ws && state.ws.readyState === 1) state.ws.send(JSON.stringify(msg));
}

function setValue(name, value, mark) {
  if (mark) state.t0 = performance.now();
  send({ type: "set", changes: { [name]: value } });
}

function rangeOf(f) {
  // the slider spans the documented range; a very wide one (1e6) gets a useful part of it, the number box takes all
  let lo = f.lo ?? 0, hi = f.hi ?? Math.max(10, Math.abs(f.default || 1) * 10);
  if (hi - lo > 1000) hi = Math.min(hi, Math.max(10, Math.abs(f.default || 1) * 10, lo + 10));
  const step = f.kind === "int" ? 1 : (hi - lo) / 1000;
  return [lo, hi, step];
}

function control(f) {
  const row = document.createElement("div");
  row.className = "row";
  const label = document.createElement("label");
  const short = f.name.split(".").pop();
  label.textContent = short;
  const range = f.lo != null || f.hi != null ? ` range [${f.lo ?? "-inf"}, ${f.hi ?? "inf"}]` : "";
  label.title = `${f.name}: ${f.doc}${f.unit ? " [" + f.unit + "]" : ""}${range}; default ${JSON.stringify(f.default)}`;
  row.title = label.title;
  const ctl = document.createElement("div");
  ctl.className = "ctl";
  const err = document.createElement("div");
  err.className = "err";
  err.id = "err-" + idOf(f.name);
  let input;
  if (f.kind === "bool") {
    input = document.createElement("input");
    input.type = "checkbox";
    input.addEventListener("change", () => setValue(f.name, input.checked, true));
  } else if (f.kind === "enum") {
    input = document.createElement("select");
    for (const c of f.choices) input.add(new Option(c, c));
    input.addEventListener("change", () => setValue(f.name, input.value, true));
  } else if (f.kind === "int" || f.kind === "float") {
    const [lo, hi, step] = rangeOf(f);
    const slider = document.createElement("input");
    slider.type = "range"; slider.min = lo; slider.max = hi; slider.step = step;
    slider.id = idOf(f.name) + "-slider";
    input = document.createElement("input");
    input.type = "number"; input.step = "any";
    const num = (v) => (f.kind === "int" ? Math.round(Number(v)) : Number(v));
    slider.addEventListener("input", () => { input.value = slider.value; setValue(f.name, num(slider.value), false); });
    slider.addEventListener("change", () => setValue(f.name, num(slider.value), true));  // release
    input.addEventListener("change", () => {
      if (input.value.trim() === "" || isNaN(Number(input.value))) { showError(f.name, `${f.name} must be a number`); return; }
      setValue(f.name, num(input.value), true);
    });
    ctl.appendChild(slider);
  } else if (f.readonly) {
    // a setting that names a file or code: shown, never set from the page (the config and the CLI set it)
    input = document.createElement("span");
    input.className = "readonly";
    input.textContent = f.kind === "custom" ? `${(f.value || []).length} custom effect(s): set in the config file`
      : `${f.value ?? "unset"} (set in the config file or on the command line)`;
  } else {
    input = document.createElement("input");
    input.type = "text";
    if (f.suggestions) {
      const dl = document.createElement("datalist");
      dl.id = idOf(f.name) + "-list";
      for (const s of f.suggestions) dl.appendChild(new Option(s, s));
      ctl.appendChild(dl);
      input.setAttribute("list", dl.id);
    }
    input.placeholder = f.kind.startsWith("opt") ? "unset" : "";
    input.addEventListener("change", () => {
      const t = input.value.trim();
      let v = t;
      if (f.kind === "optfloat") v = t === "" ? null : Number(t);
      else if (f.kind === "optstr") v = t === "" ? null : t;
      else if (f.kind === "color") v = t.split(",").map(Number);
      setValue(f.name, v, true);
    });
  }
  input.id = idOf(f.name);
  input.dataset.name = f.name;
  ctl.appendChild(input);
  row.append(label, ctl, err);
  return row;
}

function fill(settings, force) {
  // a box being typed in keeps its text, except the one whose value the server refused (``force``)
  state.settings = settings;
  for (const f of state.schema.fields) {
    const el = $(idOf(f.name));
    if (!el) continue;
    const v = settings[f.name];
    if (el.type === "checkbox") el.checked = !!v;
    else if (el.tagName === "SPAN") continue;
    else if (document.activeElement !== el || f.name === force) el.value = v == null ? "" : Array.isArray(v) ? v.join(",") : v;
    const slider = $(idOf(f.name) + "-slider");
    if (slider && (document.activeElement !== slider || f.name === force)) slider.value = v;
  }
}

function showError(name, message) {
  document.querySelectorAll(".row .err").forEach((e) => (e.textContent = ""));
  state.lastError = message;
  $("error").textContent = message;
  if (name) {
    const e = $("err-" + idOf(name));
    if (e) e.textContent = message;
  }
}

function buildControls() {
  const groups = {};
  const box = $("groups");
  for (const g of state.schema.groups) {
    const d = document.createElement("details");
    d.open = ["SSAO", "Bloom", "Depth of field", "Grading"].includes(g);
    const s = document.createElement("summary");
    s.textContent = g;
    d.appendChild(s);
    groups[g] = d;
  }
  for (const f of state.schema.fields) groups[f.group].appendChild(control(f));
  for (const g of state.schema.groups) if (groups[g].children.length > 1) box.appendChild(groups[g]);
  const presets = $("presets");
  const add = (title, kind, names) => {
    const div = document.createElement("div");
    div.append(title + ": ");
    for (const n of names) {
      const b = document.createElement("button");
      b.type = "button"; b.textContent = n; b.dataset.preset = kind + ":" + n;
      b.addEventListener("click", () => { state.t0 = performance.now(); send({ type: "preset", kind, name: n }); });
      div.appendChild(b);
    }
    presets.appendChild(div);
  };
  add("quality", "quality", state.schema.presets.quality);
  add("looks", "looks", state.schema.presets.looks);
  add("depth of field", "dof", state.schema.presets.dof);
  add("reset to", "reset", ["saved", "defaults"]);
  const view = $("view");
  for (const v of state.schema.views) view.add(new Option(v, v));
  view.value = state.schema.view;  // the session's view, not the first in the list
  view.addEventListener("change", () => { state.t0 = performance.now(); send({ type: "view", view: view.value }); });
}

function drawPasses(passes, ms) {
  const box = $("passes");
  box.textContent = "";
  const max = Math.max(1e-6, ...Object.values(passes));
  for (const [name, t] of Object.entries(passes)) {
    const row = document.createElement("div");
    row.className = "bar";
    const n = document.createElement("span"); n.className = "name"; n.textContent = name;
    const fill = document.createElement("span"); fill.className = "fill"; fill.style.width = (200 * t / max) + "px";
    const v = document.createElement("span"); v.textContent = t.toFixed(2) + " ms";
    row.append(n, fill, v);
    box.appendChild(row);
  }
  $("rendertime").textContent = `render ${ms.toFixed(1)} ms`;
}

function onMessage(ev) {
  const m = JSON.parse(ev.data);
  if (m.type === "state") {
    fill(m.settings);
    showError(null, "");
  } else if (m.type === "error") {
    if (m.settings) fill(m.settings, m.field);
    showError(m.field, m.message);
  } else if (m.type === "picked") {
    $("picked").textContent = m.name == null ? `(${m.x}, ${m.y}): no object of ${m.layer}` :
      `(${m.x}, ${m.y}): ${m.name} (${m.layer} ${m.id}, coverage ${m.coverage}); ${m.flag}`;
    showError(null, "");
  } else if (m.type === "rendered") {
    showRendered(m);
  }
}

async function showRendered(m) {
  // the image is fetched with the token header (an <img src> cannot send one) and shown from a blob URL
  state.seq = state.seq || {};
  const seq = (state.seq[m.which] = (state.seq[m.which] || 0) + 1);
  const r = await api(m.url);
  if (!r.ok) return;
  const blob = await r.blob();
  if (seq !== state.seq[m.which]) return;  // a newer render of this image arrived first
  {
    const img = m.which === "before" ? $("before") : $("current");
    const old = img.dataset.blob;
    img.onload = () => {
      if (old) URL.revokeObjectURL(old);
      if (m.which === "current") {
        state.version = m.version;
        state.view = m.view;
        if ($("view").value !== m.view) $("view").value = m.view;  // the menu shows what streams (after a reload too)
        state.renders += 1;
        // the first new image (a preview where there is one) answers the change; the full frame follows
        if (state.t0 != null) { state.lastLatencyMs = performance.now() - state.t0; state.tFull = state.t0; state.t0 = null; }
        if (!m.preview && state.tFull != null) { state.lastFullLatencyMs = performance.now() - state.tFull; state.tFull = null; }
        state.preview = !!m.preview;
        state.fullVersion = m.preview ? state.fullVersion : m.version;
        $("status").textContent = `v${m.version} ${m.view} ${m.preview ? "preview (1/4 size; the full frame follows)" : "full frame"}` +
          ` (plans built ${m.loads}, re-bound ${m.rebinds})`;
        drawPasses(m.passes, m.ms);
        if (m.error) showError(null, m.error);
      }
      layout();
    };
    img.dataset.blob = URL.createObjectURL(blob);
    img.src = img.dataset.blob;
  }
}

function connect() {
  // a dropped socket (a server restart, a network hiccup) reconnects by itself, waiting longer each time
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/ws`);
  ws.onmessage = onMessage;
  ws.onopen = () => { ws.send(JSON.stringify({ type: "auth", token: TOKEN })); state.retry = 0; state.reconnects = (state.reconnects || 0) + (state.everOpen ? 1 : 0);
                      state.everOpen = true; $("status").textContent = "connected"; };
  ws.onclose = () => {
    const wait = Math.min(10000, 250 * 2 ** (state.retry || 0));
    state.retry = (state.retry || 0) + 1;
    $("status").textContent = `disconnected; reconnecting in ${(wait / 1000).toFixed(1)} s (is clfx tune still running?)`;
    setTimeout(connect, wait);
  };
  state.ws = ws;
}

// -- viewing: zoom (fit or 1:1), pan, split, click to focus ----------------------------------------
function frameSize() {
  // the full frame's size: a preview image (a quarter of it) is shown stretched to it
  return state.schema && state.schema.size ? state.schema.size : [$("current").naturalWidth, $("current").naturalHeight];
}

function layout() {
  const img = $("current"), stage = $("stage"), canvas = $("canvas");
  if (!img.naturalWidth) return;
  const [fw, fh] = frameSize();
  for (const el of [img, $("before")]) { el.style.width = fw + "px"; el.style.height = fh + "px"; }
  const fit = Math.min(stage.clientWidth / fw, stage.clientHeight / fh);
  const z = state.zoom || fit;
  const x = state.zoom ? state.pan[0] : (stage.clientWidth - fw * z) / 2;
  const y = state.zoom ? state.pan[1] : (stage.clientHeight - fh * z) / 2;
  canvas.style.transform = `translate(${x}px, ${y}px) scale(${z})`;
  const split = state.split ?? 0.5;
  $("before").style.clipPath = `inset(0 ${100 - split * 100}% 0 0)`;
  $("divider").style.left = (split * fw) + "px";
}

function setupViewer() {
  const stage = $("stage");
  $("fit").addEventListener("click", () => { state.zoom = 0; layout(); });
  $("one").addEventListener("click", () => { state.zoom = 1; state.pan = [0, 0]; layout(); });
  $("split").addEventListener("change", (e) => { stage.classList.toggle("split", e.target.checked); layout(); });
  window.addEventListener("resize", layout);
  let drag = null;
  $("divider").addEventListener("mousedown", (e) => { drag = { kind: "split" }; e.stopPropagation(); e.preventDefault(); });
  stage.addEventListener("mousedown", (e) => { drag = { kind: "pan", x: e.clientX, y: e.clientY, moved: false, pan: state.pan.slice() }; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    if (drag.kind === "split") {
      const r = $("current").getBoundingClientRect();
      state.split = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width));
      layout();
    } else {
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
      if (drag.moved && state.zoom) { state.pan = [drag.pan[0] + dx, drag.pan[1] + dy]; layout(); }
    }
  });
  window.addEventListener("mouseup", (e) => {
    if (drag && drag.kind === "pan" && !drag.moved) {
      const img = $("current"), r = img.getBoundingClientRect();
      if (e.clientX >= r.left && e.clientX < r.right && e.clientY >= r.top && e.clientY < r.bottom) {
        const [fw, fh] = frameSize();
        const x = Math.floor((e.clientX - r.left) / r.width * fw);
        const y = Math.floor((e.clientY - r.top) / r.height * fh);
        if (e.shiftKey) {
          send({ type: "pick", x, y });  // the Cryptomatte object under the pixel: its name, no new render
        } else {
          state.t0 = performance.now();
          send({ type: "focus", x, y });
        }
      }
    }
    drag = null;
  });
}

async function save(all) {
  const r = await api("/api/save", { method: "POST", body: JSON.stringify({ all }) });
  const j = await r.json();
  $("saved").textContent = j.error ? j.error :
    `wrote ${j.path}\n\n${j.toml}\nthe same image:\n${j.command}\n\nor with flags:\n${j.flags}`;
}

function setupSaving() {
  $("save").addEventListener("click", () => save(false));
  $("saveall").addEventListener("click", () => save(true));
  $("load").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    if (!file) return;
    const r = await api("/api/load", { method: "POST", body: await file.text() });
    const j = await r.json();
    if (j.error) showError(null, `${file.name}: ${j.error}`);
    else { fill(j.settings); showError(null, ""); }
  });
}

async function main() {
  const r = await api("/api/schema");
  if (!r.ok) { $("status").textContent = await r.text(); return; }
  state.schema = await r.json();
  buildControls();
  fill(Object.fromEntries(state.schema.fields.map((f) => [f.name, f.value])));
  setupViewer();
  setupSaving();
  connect();
}

main();
