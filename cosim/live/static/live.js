// The live page: plots, a top view, current values and controls over one websocket.
// Everything it shows comes from the server (cosim/live/server.py); it fetches nothing else.
"use strict";
(() => {
  const token = document.body.dataset.token;
  const $ = (id) => document.getElementById(id);
  const COLOURS = ["#1f77b4", "#08306b", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                   "#8c564b", "#e377c2", "#7f7f7f", "#17becf"];
  const MAX_POINTS = 20000;  // per trace: the plots' window
  const AXIS_FONT = "12px system-ui, sans-serif";  // the value axes', measured to size them
  const TICK_ROOM_PX = 30;  // plot height per labelled tick (a 12 px label and its gap)
  const stats = { messages: 0, rowMessages: 0, redraws: 0, drawMs: 0, rowTimes: [], lastT: null,
                  firstDrawn: {} };  // firstDrawn: each series' first drawn time, by ref
  window.liveStats = stats;  // read by the browser test
  let hello = null, col = {}, pending = [], scheduled = false, latest = null;
  let current = {}, controlsByRef = {}, nextClientId = 1, ended = false;

  const ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    stats.messages += 1;
    (handlers[msg.type] || (() => {}))(msg);
  };
  ws.onclose = () => { if (!ended) setStatus("disconnected"); };
  const send = (obj) => ws.readyState === 1 && ws.send(JSON.stringify(obj));

  const handlers = {
    hello(msg) {
      hello = msg;
      document.title = `live: ${msg.title}`;
      $("title").textContent = msg.title;
      msg.columns.forEach((c, i) => { col[c] = i; });
      current = msg.values;
      buildPlots(msg);
      buildControls(msg);
      buildTransport(msg);
      $("scene-box").hidden = !msg.has_scene;
      msg.events.forEach((e) => addEvent(e.t, e.set, "scenario"));
      msg.notes.forEach(onNote);
      onState(msg.state);
      if (msg.rows.length) addRows(msg.rows);
      if (msg.scene) drawScene(msg.scene);
    },
    update(msg) {
      if (msg.rows.length) {
        stats.rowMessages += 1;
        stats.rowTimes.push(msg.rows[msg.rows.length - 1][0]);
        addRows(msg.rows);
      }
      msg.notes.forEach(onNote);
      onState(msg.state);
      if (msg.scene) drawScene(msg.scene);
    },
    queued(msg) { feedback(msg.client_id, "queued for the next step", ""); },
    rejected(msg) {
      feedback(msg.client_id, msg.reason, "rejected");
      showMessage(`refused: ${msg.reason}`);
      resetControls(msg.set);
    },
    error(msg) { showMessage(msg.reason); },
  };

  // --- status, transport, messages ----------------------------------------------------------
  function setStatus(text) { const s = $("status"); s.textContent = text; s.className = `badge ${text}`; }
  function onState(state) {
    stats.heldAt = state.held_at;  // where a paused run waits (null while it steps)
    if (!ended) setStatus(state.run);
    $("pace").value = state.pace;
    $("pause").disabled = state.paused || ended;
    $("resume").disabled = !state.paused || ended;
    $("step").disabled = ended;
    $("stop").disabled = ended || state.stopping;
  }
  function buildTransport(msg) {
    const pace = $("pace");
    msg.paces.forEach((p) => pace.add(new Option(p === "max" ? "as fast as it can" : p, p)));
    pace.onchange = () => send({ cmd: "pace", pace: pace.value });
    $("pause").onclick = () => send({ cmd: "pause" });
    $("resume").onclick = () => send({ cmd: "resume" });
    $("step").onclick = () => send({ cmd: "step" });
    $("stop").onclick = () => send({ cmd: "stop" });
  }
  function showMessage(text, kind) {
    const m = $("message");
    m.textContent = text; m.className = kind || ""; m.hidden = false;
  }
  function fmt(v) {
    if (typeof v === "number") return Number.isInteger(v) ? String(v) : v.toPrecision(5);
    return String(v);
  }

  // --- plots: one uPlot (canvas) per panel, stacked, on one time axis -------------------------
  // Each row is appended to plain arrays; a redraw hands uPlot the arrays it already has, so
  // its cost grows with the points on screen, not with the history of updates.
  let panels = [], xs = [];
  function buildPlots(msg) {
    const box = $("plots"), width = Math.max(300, box.clientWidth - 4);
    const legend = document.createElement("div"); legend.id = "plot-legend";
    const ySize = valueAxisSize(msg.panels);
    msg.panels.forEach((p, i) => {
      const div = document.createElement("div"); div.className = "panel"; box.append(div);
      const last = i === msg.panels.length - 1;
      const xAxis = { size: last ? 40 : 8, values: last ? undefined : () => [],
                      label: last ? "time (s)" : undefined, labelSize: last ? 16 : 0 };
      const yAxis = { label: p.title, size: ySize, labelSize: 18, font: AXIS_FONT };
      if (p.ticks) {
        const ticks = Object.keys(p.ticks).map(Number);
        yAxis.splits = () => ticks;
        yAxis.values = (u, vals) => vals.map((v) => p.ticks[String(v)] ?? "");
      }
      // The plot's own height; the bottom panel's time axis comes on top of it.
      const plotHeight = p.band ? 52 : p.ticks
        ? Math.max(60, TICK_ROOM_PX * Object.keys(p.ticks).length) : 122;
      const height = plotHeight + xAxis.size + xAxis.labelSize;
      const base = { width, height, legend: { show: false }, cursor: { show: false },
                     scales: { x: { time: false, range: [msg.start_time, msg.stop_time] } } };
      if (p.band) {  // the values of one column as a band of colours (the EI, thesis 5.3)
        if (!(p.band in col)) return;
        const ys = [];
        const u = new uPlot({ ...base, series: [{}, { show: false }],
          scales: { ...base.scales, y: { range: [0, 1] } },
          axes: [xAxis, { ...yAxis, values: () => [] }],
          hooks: { draw: [(plot) => drawBand(plot, xs, ys, p.colors || {})] } }, [xs, ys], div);
        panels.push({ u, series: [{ col: col[p.band], ref: p.band, ys }] });
        Object.entries(p.colors || {}).forEach(([v, c]) => addLegend(legend, `${p.title} ${v}`, c, true));
        return;
      }
      const series = (p.series || []).filter((sr) => sr.ref in col).map((sr, k) => ({
        col: col[sr.ref], ref: sr.ref, ys: [], label: sr.label || sr.ref,
        hideStart: Boolean(sr.hide_start),
        color: sr.color || COLOURS[(panels.length + k) % COLOURS.length] }));
      const ticks = p.ticks ? Object.keys(p.ticks).map(Number) : null;
      const scales = ticks ? { ...base.scales, y: { range: [Math.min(...ticks) - 0.3,
                                                            Math.max(...ticks) + 0.3] } }
        : base.scales;
      const opts = { ...base, scales, axes: [xAxis, yAxis],
        series: [{}, ...series.map((sr) => ({ label: sr.label, stroke: sr.color, width: 1.5,
          points: { show: false },
          paths: p.shape === "hv" ? uPlot.paths.stepped({ align: 1 }) : undefined }))] };
      const u = new uPlot(opts, [xs, ...series.map((sr) => sr.ys)], div);
      panels.push({ u, series });
      series.forEach((sr) => addLegend(legend, sr.label, sr.color, false));
    });
    box.append(legend);
  }
  function addLegend(legend, label, colour, box) {
    const span = document.createElement("span"), mark = document.createElement("i");
    mark.className = box ? "box" : "line"; mark.style.background = colour;
    span.append(mark, label); legend.append(span);
  }
  // One width for every panel's value axis (so their time axes line up), wide enough for the
  // widest tick label (the mode names) beside the axis title.
  function valueAxisSize(panelsIn) {
    const ctx = document.createElement("canvas").getContext("2d");
    ctx.font = AXIS_FONT;
    const labels = panelsIn.flatMap((p) => Object.values(p.ticks || {}));
    const widest = Math.max(0, ...labels.map((t) => ctx.measureText(String(t)).width));
    return Math.max(60, Math.ceil(widest) + 10 + 5 + 6);  // tick, gap, margin (px)
  }
  function drawBand(u, x, ys, colours) {
    const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
    ctx.save();
    for (let i = 0; i < x.length; i++) {
      const c = colours[String(ys[i])];
      if (!c) continue;
      const x0 = u.valToPos(x[i], "x", true);
      const x1 = i + 1 < x.length ? u.valToPos(x[i + 1], "x", true) : x0 + 1;
      ctx.fillStyle = c; ctx.fillRect(x0, top, Math.max(1, x1 - x0), h);
    }
    ctx.restore();
  }
  function addRows(rows) {
    for (const r of rows) pending.push(r);
    latest = rows[rows.length - 1];
    stats.lastT = latest[0];
    if (!scheduled) { scheduled = true; requestAnimationFrame(draw); }
  }
  function draw() {
    const began = performance.now();
    scheduled = false;
    const rows = pending; pending = [];
    if (!rows.length) return;
    for (const r of rows) {
      const start = r[0] <= hello.start_time;  // the start values, not results: not drawn
      if (!start) xs.push(r[0]);
      for (const p of panels) {
        for (const sr of p.series) {
          const v = r[sr.col];
          let y = typeof v === "boolean" ? Number(v) : typeof v === "number" ? v : null;
          if (start) { sr.start = y; continue; }
          if (sr.hideStart && !sr.computed && y === sr.start) y = null;  // not computed yet
          else sr.computed = true;
          if (y !== null && !(sr.ref in stats.firstDrawn)) stats.firstDrawn[sr.ref] = r[0];
          sr.ys.push(y);
        }
      }
    }
    if (xs.length > MAX_POINTS) {  // the plots' window: the oldest points go
      const cut = xs.length - MAX_POINTS;
      xs.splice(0, cut);
      panels.forEach((p) => p.series.forEach((sr) => sr.ys.splice(0, cut)));
    }
    const t0 = performance.now();
    panels.forEach((p) => p.u.setData([xs, ...p.series.map((sr) => sr.ys)], true));
    stats.plotMs = (stats.plotMs || 0) + performance.now() - t0;
    showValues(latest);
    stats.redraws += 1;
    stats.drawMs += performance.now() - began;
  }
  function showValues(row) {
    const t = row[0];
    $("clock").textContent = `t = ${t.toFixed(2)} s of ${hello.stop_time} s`;
    $("progress").value = (t - hello.start_time) / (hello.stop_time - hello.start_time);
    const body = $("values").tBodies[0];
    if (!body.rows.length) {
      hello.outputs.forEach((o) => {
        const tr = body.insertRow();
        tr.insertCell().textContent = o.ref;
        tr.insertCell();
        tr.insertCell().textContent = o.unit || "";
      });
    }
    hello.outputs.forEach((o, i) => { body.rows[i].cells[1].textContent = fmt(row[i + 1]); });
  }

  // --- top view -------------------------------------------------------------------------------
  function drawScene(scene) {
    const cv = $("scene"), g = cv.getContext("2d"), W = cv.width, H = cv.height;
    const [x0, x1, y0, y1] = scene.bounds;
    const s = Math.min(W / (x1 - x0), H / (y1 - y0));
    const ox = (W - s * (x1 - x0)) / 2, oy = (H - s * (y1 - y0)) / 2;
    const P = ([x, y]) => [ox + (x - x0) * s, H - oy - (y - y0) * s];
    g.clearRect(0, 0, W, H);
    for (const sh of scene.shapes) {
      g.save();
      g.strokeStyle = sh.color || "#333"; g.fillStyle = sh.fill || sh.color || "#333";
      g.lineWidth = sh.width || 1; g.setLineDash(sh.dash || []);
      if (sh.kind === "line" || sh.kind === "polygon") {
        g.beginPath();
        sh.points.forEach((p, i) => { const [u, v] = P(p); i ? g.lineTo(u, v) : g.moveTo(u, v); });
        if (sh.kind === "polygon") { g.closePath(); g.fill(); }
        g.stroke();
      } else if (sh.kind === "circle") {
        const [u, v] = P(sh.center);
        g.beginPath(); g.arc(u, v, Math.max(1, sh.radius * s), 0, 2 * Math.PI);
        if (sh.fill) g.fill();
        g.stroke();
      } else if (sh.kind === "text") {
        const [u, v] = P(sh.at);
        g.font = "12px system-ui, sans-serif"; g.fillText(sh.text, u, v);
      }
      g.restore();
    }
    const bar = P([x0, y0]);  // a 1 m scale bar
    g.fillStyle = "#333"; g.fillRect(bar[0] + 8, bar[1] - 10, s, 3);
    g.font = "11px system-ui, sans-serif"; g.fillText("1 m", bar[0] + 8, bar[1] - 14);
    $("legend").innerHTML = "";
    (scene.legend || []).forEach((l) => {
      const span = document.createElement("span"), box = document.createElement("i");
      box.style.background = l.color; span.append(box, l.label); $("legend").append(span);
    });
    $("scene-note").textContent = scene.note || "";
  }

  // --- controls -------------------------------------------------------------------------------
  function buildControls(msg) {
    const byRef = Object.fromEntries(msg.controls.map((c) => [c.ref, c]));
    msg.featured.filter((f) => f.ref in byRef).forEach((f) =>
      $("featured").append(control({ ...byRef[f.ref], ...f, declared: byRef[f.ref] })));
    msg.controls.forEach((c) => $("all-controls").append(control({ ...c, declared: c })));
  }
  function control(c) {
    const row = document.createElement("div"), id = `c-${Math.random().toString(36).slice(2)}`;
    row.className = "control"; row.dataset.ref = c.ref;
    const label = document.createElement("label");
    label.textContent = c.label || c.ref; label.htmlFor = id; label.title = c.description;
    const widget = document.createElement("div"); widget.className = "widget";
    const info = document.createElement("div"); info.className = "info";
    const fb = document.createElement("div"); fb.className = "feedback";
    const d = c.declared;
    const range = (d.min !== null || d.max !== null)
      ? `, declared range ${d.min ?? "-inf"} to ${d.max ?? "inf"}` : "";
    info.textContent = `${d.fmi_type} ${d.causality}${d.unit ? `, unit ${d.unit}` : ""}${range}`
      + (c.disabled ? ` (${c.disabled})` : "") + (d.description ? `: ${d.description}` : "");
    let inputs = [];
    const value = () => current[c.ref];
    if (c.choices) {
      const sel = document.createElement("select");
      c.choices.forEach((ch) => sel.add(new Option(ch, ch)));
      if (!c.choices.includes(value())) sel.add(new Option(value(), value()));
      inputs = [sel];
    } else if (d.type === "Boolean") {
      const box = document.createElement("input"); box.type = "checkbox"; inputs = [box];
    } else if (d.type === "String") {
      const box = document.createElement("input"); box.type = "text"; inputs = [box];
    } else {
      const num = document.createElement("input"); num.type = "number";
      num.step = c.step ?? (d.type === "Integer" ? 1 : "any");
      const lo = c.min ?? d.min, hi = c.max ?? d.max;
      if (lo !== null && lo !== undefined && hi !== null && hi !== undefined) {
        const slider = document.createElement("input"); slider.type = "range";
        slider.min = lo; slider.max = hi; slider.step = c.step ?? (d.type === "Integer" ? 1 : (hi - lo) / 200);
        slider.oninput = () => { num.value = slider.value; };
        inputs = [slider, num];
      } else inputs = [num];
    }
    inputs.forEach((el) => { el.disabled = Boolean(c.disabled); el.dataset.role = el.type; });
    inputs[inputs.length - 1].id = id;
    const read = (el) => {
      if (el.type === "checkbox") return el.checked;
      if (d.type === "String" || c.choices) return el.value;
      const text = el.value.trim();
      return text !== "" && Number.isFinite(Number(text)) ? Number(text) : text;
    };
    inputs.forEach((el) => {
      el.onchange = () => {
        const cid = nextClientId++;
        row.dataset.pending = cid;
        fb.textContent = "sending…"; fb.className = "feedback";
        send({ cmd: "set", values: { [c.ref]: read(el) }, client_id: cid });
      };
    });
    row.reset = () => {
      const v = value();
      inputs.forEach((el) => { if (el.type === "checkbox") el.checked = Boolean(v); else el.value = v; });
    };
    row.feedback = (text, kind) => { fb.textContent = text; fb.className = `feedback ${kind}`; };
    row.reset();
    widget.append(...inputs);
    row.append(label, widget, info, fb);
    (controlsByRef[c.ref] = controlsByRef[c.ref] || []).push(row);
    return row;
  }
  function rowsFor(ref) { return controlsByRef[ref] || []; }
  function feedback(clientId, text, kind) {
    Object.values(controlsByRef).flat().filter((r) => r.dataset.pending === String(clientId))
      .forEach((r) => r.feedback(text, kind));
  }
  function resetControls(set) { Object.keys(set || {}).forEach((ref) => rowsFor(ref).forEach((r) => r.reset())); }

  // --- notes: what happened to the changes, and the end of the run ---------------------------
  function onNote(note) {
    const refs = Object.keys(note.set || {});
    if (note.kind === "accepted") {
      refs.forEach((ref) => rowsFor(ref).forEach((r) => r.feedback(`accepted: applies before the step at t = ${note.t} s`, "")));
    } else if (note.kind === "applied") {
      Object.assign(current, note.set);
      addEvent(note.t, note.set, "user");
      refs.forEach((ref) => rowsFor(ref).forEach((r) => { r.reset(); r.feedback(`applied at t = ${note.t} s`, "applied"); }));
    } else if (note.kind === "rejected") {
      showMessage(`refused: ${note.reason}`);
      refs.forEach((ref) => rowsFor(ref).forEach((r) => { r.reset(); r.feedback(note.reason, "rejected"); }));
    } else if (note.kind === "ended") {
      ended = true;
      setStatus(note.status);
      const why = note.failure ? ` (${note.failure.reason} at t = ${note.failure.time_s} s)` : "";
      showMessage(`run ${note.status}${why}; its folder: ${note.out}`, "info");
      onState({ run: note.status, pace: $("pace").value, paused: true, stopping: true });
    } else if (note.kind === "error") {
      showMessage(note.reason);
    }
  }
  function addEvent(t, set, kind) {
    const li = document.createElement("li");
    li.className = kind;
    li.textContent = `t = ${t} s: ${Object.entries(set).map(([k, v]) => `${k} = ${v}`).join(", ")}`
      + (kind === "user" ? " (from this page)" : "");
    $("events").append(li);
  }
})();
