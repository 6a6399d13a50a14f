"use strict";
// The viewer page: sliders and the mouse change named values; the server renders them.
(() => {
  const token = document.querySelector('meta[name="raytrace-token"]').content;
  const $ = (id) => document.getElementById(id);
  const img = $("view"), stage = $("stage"), banner = $("error"), status = $("status");
  let values = {}, fileValues = {}, sliders = [], size = [320, 240], coarse = 4;
  let generation = -1, pending = null, inflight = false, fullTimer = null, frames = 0;
  let frame = null;  // the orbit frame e1, e2, e3 (for panning in the view plane)
  let ortho = false, orthoHeight = 2;
  window.raytraceFrames = [];
  window.raytraceValues = () => ({ ...values });  // the view as the server gets it

  async function api(path, body) {
    const options = { method: body === undefined ? "GET" : "POST",
                      headers: { "X-Raytrace-Token": token, "Content-Type": "application/json" } };
    if (body !== undefined) options.body = JSON.stringify(body);
    return fetch(path, options);
  }

  function showError(text) {
    banner.textContent = text || "";
    banner.hidden = !text;
  }

  function buildSliders() {
    const form = $("sliders");
    form.replaceChildren();
    for (const s of sliders) {
      const label = document.createElement("label");
      const input = document.createElement("input");
      Object.assign(input, { type: "range", min: s.min, max: s.max, step: s.step,
                             name: s.name, id: "slider-" + s.name });
      input.value = values[s.name];
      const out = document.createElement("output");
      out.id = "value-" + s.name;
      label.append(s.label + " ", out, input);
      input.addEventListener("input", () => { values[s.name] = Number(input.value); changed(); });
      form.append(label);
    }
    syncSliders();
  }

  function syncSliders() {
    for (const s of sliders) {
      const input = $("slider-" + s.name);
      if (input) input.value = values[s.name];
      const out = $("value-" + s.name);
      if (out) out.textContent = Number(values[s.name]).toPrecision(4);
    }
  }

  // a change: a coarse frame now (or as soon as the last one is back), the full one when still
  function changed() {
    syncSliders();
    request("coarse");
    clearTimeout(fullTimer);
    fullTimer = setTimeout(() => request("full"), 250);
  }

  function request(quality) {
    pending = quality;
    if (!inflight) send();
  }

  async function send() {
    const quality = pending;
    pending = null;
    inflight = true;
    const started = performance.now();
    try {
      const response = await api("/api/render", { values, quality });
      if (response.ok) {
        const info = JSON.parse(response.headers.get("X-Raytrace-Info"));
        const blob = await response.blob();
        const old = img.src;
        img.src = URL.createObjectURL(blob);
        img.hidden = false;
        if (old) URL.revokeObjectURL(old);
        const ms = performance.now() - started;
        let text = `${info.quality} ${info.width}x${info.height}, render ${info.render_seconds.toFixed(3)} s` +
                   `, frame ${(ms / 1000).toFixed(3)} s, re-solved ${info.resolved}`;
        if (info.undecided !== undefined) text += `, undecided ${info.undecided}`;
        if (info.band !== undefined) text += `, band ${info.band}`;
        const now = performance.now();
        const recent = window.raytraceFrames.filter((f) => now - f.shown_at < 1000).length + 1;
        if (recent > 1) text += `, ${recent} frames/s`;
        status.textContent = text;
        frames += 1;
        info.shown_at = performance.now();
        info.round_trip = ms / 1000;
        window.raytraceFrames.push(info);  // (what the browser tests and the frame rate read)
        document.body.dataset.frames = frames;
        document.body.dataset.quality = info.quality;
        if (!banner.dataset.scene) showError("");
      } else {
        const body = await response.json();
        showError(body.error);
      }
    } catch (err) {
      showError("the viewer's server does not answer (" + err + ")");
    }
    inflight = false;
    if (pending) send();
  }

  async function poll() {
    try {
      const response = await api("/api/state");
      const state = await response.json();
      if (!response.ok) { showError(state.error); return; }
      if (state.generation !== generation) {
        generation = state.generation;
        document.body.dataset.generation = generation;
        $("path").textContent = state.path;
        if (!$("save-scene").value) $("save-scene").value = state.save_as[0];
        if (!$("save-exr").value) $("save-exr").value = state.save_as[1];
        if (state.error) {
          banner.dataset.scene = "1";
          showError(state.error);
          if (!frames) status.textContent = "no picture yet: fix the scene file and it reloads";
        } else {
          delete banner.dataset.scene;
          showError("");
          // keep the user's view, except where the file's own value changed
          for (const [key, value] of Object.entries(state.values)) {
            if (!(key in values) || fileValues[key] !== value) values[key] = value;
          }
          fileValues = state.values;
          sliders = state.sliders;
          size = state.size;
          coarse = state.coarse;
          frame = state.frame;
          ortho = state.projection === "orthographic";
          orthoHeight = state.view_height;
          img.width = size[0];
          img.height = size[1];
          buildSliders();
          request("full");
        }
      }
    } catch (err) {
      showError("the viewer's server does not answer (" + err + ")");
    }
  }

  // mouse: drag orbits, shift+drag or the right button pans, the wheel zooms
  let drag = null;
  stage.addEventListener("contextmenu", (e) => e.preventDefault());
  stage.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    stage.setPointerCapture(e.pointerId);
    stage.classList.add("dragging");
  });
  stage.addEventListener("pointermove", (e) => {
    if (!drag || !frame) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) pan(dx, dy);
    else {
      values.azimuth = ((values.azimuth - 0.5 * dx + 540) % 360) - 180;
      values.elevation = Math.max(-89, Math.min(89, values.elevation + 0.5 * dy));
    }
    changed();
  });
  const release = () => { drag = null; stage.classList.remove("dragging"); };
  stage.addEventListener("pointerup", release);
  stage.addEventListener("pointercancel", release);
  stage.addEventListener("wheel", (e) => {
    e.preventDefault();
    values.distance *= Math.exp(0.0015 * e.deltaY);
    changed();
  }, { passive: false });

  function pan(dx, dy) {
    const rad = Math.PI / 180, az = values.azimuth * rad, el = values.elevation * rad;
    const [e1, e2, e3] = frame;
    const back = [0, 1, 2].map((k) => Math.cos(el) * (Math.cos(az) * e1[k] + Math.sin(az) * e2[k]) + Math.sin(el) * e3[k]);
    const right = [0, 1, 2].map((k) => Math.sin(az) * e1[k] - Math.cos(az) * e2[k]);
    const up = [0, 1, 2].map((k) => back[(k + 1) % 3] * right[(k + 2) % 3] - back[(k + 2) % 3] * right[(k + 1) % 3]);
    // world units per screen pixel at the target: the view height over the picture height
    const height = ortho ? orthoHeight * values.distance / fileValues.distance
                         : 2 * values.distance * Math.tan(values.fov * rad / 2);
    const perPixel = height / img.height;
    const names = ["target_x", "target_y", "target_z"];
    names.forEach((name, k) => { values[name] += perPixel * (dx * right[k] - dy * up[k]); });
  }

  $("reset").addEventListener("click", () => { values = { ...fileValues }; changed(); });
  $("save").addEventListener("click", async () => {
    $("saved").textContent = "saving...";
    const response = await api("/api/save", { values, scene: $("save-scene").value,
                                              exr: $("save-exr").value });
    const body = await response.json();
    $("saved").textContent = response.ok ? "wrote " + body.written.join(", ") : body.error;
  });

  poll();
  setInterval(poll, 500);
})();
