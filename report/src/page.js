// The viewer of a cosync report: parses the embedded trajectory.csv, lets the reader pick
// nodes and signals, draws them on a canvas with a zoomable time axis, and marks events and
// where a run stopped. Written for this page; no library.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("cosync-data").textContent);
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];

  // trajectory.csv: a header, then one row of numbers per record.
  const lines = data.trajectory.split("\n").filter((l) => l.length > 0);
  const header = lines[0].split(",").filter((h, k, all) => h.length > 0 || k < all.length - 1);
  const columns = header.map(() => []);
  for (let r = 1; r < lines.length; r++) {
    const f = lines[r].split(",");
    for (let c = 0; c < header.length; c++) columns[c].push(parseFloat(f[c]));
  }
  const t = columns[header.indexOf("t")] || [];

  // For the tests: every parsed value written back, as CSV, when asked for by the address.
  // `String(-0)` is "0": the sign of zero is written explicitly, so every bit survives.
  if (location.hash === "#selftest") {
    const text = (v) => (Object.is(v, -0) ? "-0" : String(v));
    const out = [header.join(",")];
    for (let r = 0; r < t.length; r++) out.push(columns.map((c) => text(c[r])).join(","));
    const pre = document.getElementById("cosync-selftest");
    pre.textContent = out.join("\n");
    pre.setAttribute("data-rows", String(t.length));
  }

  // Columns are `<member>.<signal>`: node3.y, edge2.v, exo1.d.
  const members = [];
  const signals = [];
  header.forEach((h) => {
    const dot = h.indexOf(".");
    if (dot < 0) return;
    const m = h.slice(0, dot), s = h.slice(dot + 1);
    if (!members.includes(m)) members.push(m);
    if (!signals.includes(s)) signals.push(s);
  });
  const nodeNumber = (m) => { const k = /^node(\d+)$/.exec(m); return k ? +k[1] : 0; };
  const chosenMembers = new Set(members.filter((m) => nodeNumber(m) >= 1 && nodeNumber(m) <= 8));
  if (chosenMembers.size === 0 && members.length) chosenMembers.add(members[0]);
  const chosenSignals = new Set([signals.includes("y") ? "y" : signals[0]]);

  function boxes(id, names, chosen) {
    const host = document.getElementById(id);
    names.forEach((n) => {
      const label = document.createElement("label");
      const box = document.createElement("input");
      box.type = "checkbox";
      box.checked = chosen.has(n);
      box.dataset.name = n;
      box.addEventListener("change", () => {
        if (box.checked) chosen.add(n); else chosen.delete(n);
        draw();
      });
      label.appendChild(box);
      label.appendChild(document.createTextNode(" " + n));
      host.appendChild(label);
    });
  }
  boxes("members", members, chosenMembers);
  boxes("signals", signals, chosenSignals);
  function setAll(on) {
    document.querySelectorAll("#members input").forEach((b) => {
      b.checked = on;
      if (on) chosenMembers.add(b.dataset.name); else chosenMembers.delete(b.dataset.name);
    });
    draw();
  }
  document.getElementById("members-all").addEventListener("click", () => setAll(true));
  document.getElementById("members-none").addEventListener("click", () => setAll(false));

  const full = [t.length ? t[0] : 0, t.length ? t[t.length - 1] : 1];
  let view = full.slice();
  if (data.stop && data.stop.t > view[1]) view[1] = data.stop.t;
  const whole = view.slice();

  const canvas = document.getElementById("plot");
  const ctx = canvas.getContext("2d");
  const pad = { left: 80, right: 20, top: 20, bottom: 44 };
  const plotW = () => canvas.width - pad.left - pad.right;
  const plotH = () => canvas.height - pad.top - pad.bottom;
  const xPx = (x) => pad.left + (x - view[0]) / (view[1] - view[0]) * plotW();
  const xOf = (px) => view[0] + (px - pad.left) / plotW() * (view[1] - view[0]);

  function ticks(lo, hi, n) {
    const step0 = (hi - lo) / n;
    const mag = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= step0) || step0;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toPrecision(12));
    return out;
  }
  const fmt = (v) => (Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-3 && v !== 0)) ? v.toExponential(1) : String(+v.toPrecision(6));

  let drag = null;
  function draw() {
    const shown = [];
    header.forEach((h, c) => {
      const dot = h.indexOf(".");
      if (dot < 0) return;
      if (chosenMembers.has(h.slice(0, dot)) && chosenSignals.has(h.slice(dot + 1))) shown.push(c);
    });
    let lo = Infinity, hi = -Infinity;
    shown.forEach((c) => {
      for (let r = 0; r < t.length; r++) {
        if (t[r] < view[0] || t[r] > view[1]) continue;
        const v = columns[c][r];
        if (isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
      }
    });
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { lo -= 0.5; hi += 0.5; }
    const padY = 0.05 * (hi - lo); lo -= padY; hi += padY;
    const yPx = (y) => pad.top + (hi - y) / (hi - lo) * plotH();

    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.font = "13px sans-serif";
    ctx.strokeStyle = "#e3e3e3"; ctx.fillStyle = "#333"; ctx.lineWidth = 1;
    ticks(view[0], view[1], 10).forEach((x) => {
      const p = xPx(x);
      ctx.beginPath(); ctx.moveTo(p, pad.top); ctx.lineTo(p, pad.top + plotH()); ctx.stroke();
      ctx.textAlign = "center"; ctx.fillText(fmt(x), p, pad.top + plotH() + 16);
    });
    ticks(lo, hi, 8).forEach((y) => {
      const p = yPx(y);
      ctx.beginPath(); ctx.moveTo(pad.left, p); ctx.lineTo(pad.left + plotW(), p); ctx.stroke();
      ctx.textAlign = "right"; ctx.fillText(fmt(y), pad.left - 6, p + 4);
    });
    ctx.textAlign = "center";
    ctx.fillText("t [s]", pad.left + plotW() / 2, canvas.height - 6);
    ctx.strokeStyle = "#888";
    ctx.strokeRect(pad.left, pad.top, plotW(), plotH());

    ctx.save();
    ctx.beginPath(); ctx.rect(pad.left, pad.top, plotW(), plotH()); ctx.clip();
    const legend = document.getElementById("legend");
    legend.textContent = "";
    shown.forEach((c, k) => {
      const colour = PALETTE[k % PALETTE.length];
      ctx.strokeStyle = colour; ctx.lineWidth = 1.5;
      ctx.beginPath();
      let open = false;
      for (let r = 0; r < t.length; r++) {
        const v = columns[c][r];
        if (!isFinite(v) || t[r] < view[0] - (view[1] - view[0]) || t[r] > view[1] + (view[1] - view[0])) { open = false; continue; }
        const x = xPx(t[r]), y = yPx(v);
        if (open) ctx.lineTo(x, y); else { ctx.moveTo(x, y); open = true; }
      }
      ctx.stroke();
      const item = document.createElement("span");
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = colour;
      item.appendChild(sw); item.appendChild(document.createTextNode(header[c]));
      legend.appendChild(item);
    });
    // Events in blue, the stop of a run that did not complete in red, both dashed.
    const marks = data.events.map((e) => [e.t, String(e.action), "#285ac8"]);
    if (data.stop) marks.push([data.stop.t, String(data.stop.what) + " at t = " + data.stop.t, "#c80000"]);
    ctx.setLineDash([8, 5]);
    marks.forEach(([tm, label, colour]) => {
      if (tm < view[0] || tm > view[1]) return;
      const p = xPx(tm);
      ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(p, pad.top); ctx.lineTo(p, pad.top + plotH()); ctx.stroke();
      ctx.textAlign = "left"; ctx.fillText(label, p + 4, pad.top + 14);
    });
    ctx.setLineDash([]);
    if (drag && drag.to !== null) {
      ctx.fillStyle = "rgba(31,119,180,0.15)";
      ctx.fillRect(Math.min(drag.from, drag.to), pad.top, Math.abs(drag.to - drag.from), plotH());
    }
    ctx.restore();
    if (shown.length === 0) {
      ctx.fillStyle = "#666"; ctx.textAlign = "center";
      ctx.fillText("Pick at least one node or edge and one signal above.", pad.left + plotW() / 2, pad.top + plotH() / 2);
    }
  }

  const px = (ev) => (ev.offsetX / canvas.clientWidth) * canvas.width;
  canvas.addEventListener("mousedown", (ev) => { drag = { from: px(ev), to: null }; });
  canvas.addEventListener("mousemove", (ev) => { if (drag) { drag.to = px(ev); draw(); } });
  window.addEventListener("mouseup", () => {
    if (drag && drag.to !== null && Math.abs(drag.to - drag.from) > 4) {
      const a = xOf(Math.min(drag.from, drag.to)), b = xOf(Math.max(drag.from, drag.to));
      view = [Math.max(a, whole[0]), Math.min(b, whole[1])];
    }
    drag = null; draw();
  });
  canvas.addEventListener("wheel", (ev) => {
    ev.preventDefault();
    const at = xOf(px(ev)), f = ev.deltaY > 0 ? 1.25 : 0.8;
    const a = Math.max(whole[0], at - (at - view[0]) * f), b = Math.min(whole[1], at + (view[1] - at) * f);
    if (b - a > 1e-12) view = [a, b];
    draw();
  }, { passive: false });
  const reset = () => { view = whole.slice(); draw(); };
  canvas.addEventListener("dblclick", reset);
  document.getElementById("zoom-reset").addEventListener("click", reset);
  draw();
})();
