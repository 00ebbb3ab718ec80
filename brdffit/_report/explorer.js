// brdffit explorer: the views of one incidence (and channel), redrawn from DATA whenever a control changes.
(function () {
  "use strict";
  const D = DATA;
  const state = { inc: 0, channel: D.channels[0], fit: D.fits[0], log: true, cosine: false, shown: {} };
  D.fits.forEach(function (f) { state.shown[f] = true; });
  const COLOURS = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#f0e442", "#000000"];

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) { e.setAttribute(k, attrs[k]); });
    if (text !== undefined) { e.textContent = text; }
    return e;
  }

  function controls() {
    const box = document.getElementById("controls");
    const n = D.incidences.length;
    const lab = el("label", {}, "incidence ");
    const range = el("input", { type: "range", id: "incidence", min: 0, max: n - 1, step: 1, value: 0 });
    const shown = el("span", { id: "incidence-label" }, D.incidences[0].label);
    range.addEventListener("input", function () { state.inc = +range.value; draw(); });
    lab.appendChild(range); lab.appendChild(shown); box.appendChild(lab);
    if (D.channels.length > 1) {
      const cl = el("label", {}, "channel ");
      const sel = el("select", { id: "channel" });
      D.channels.forEach(function (c) { sel.appendChild(el("option", { value: c }, c)); });
      sel.addEventListener("change", function () { state.channel = sel.value; draw(); });
      cl.appendChild(sel); box.appendChild(cl);
    }
    D.fits.forEach(function (f, i) {
      const l = el("label", {});
      const cb = el("input", { type: "checkbox", id: "show-" + i, checked: "checked" });
      cb.addEventListener("change", function () { state.shown[f] = cb.checked; draw(); });
      l.appendChild(cb); l.appendChild(document.createTextNode(" " + f)); box.appendChild(l);
    });
    if (D.fits.length > 1) {
      const fl = el("label", {}, "residuals of ");
      const fs = el("select", { id: "fit" });
      D.fits.forEach(function (f) { fs.appendChild(el("option", { value: f }, f)); });
      fs.addEventListener("change", function () { state.fit = fs.value; draw(); });
      fl.appendChild(fs); box.appendChild(fl);
    }
    [["log", "log scale", true], ["cosine", "× cos θo", false]].forEach(function (t) {
      const l = el("label", {});
      const cb = el("input", { type: "checkbox", id: t[0] });
      if (t[2]) { cb.checked = true; }
      cb.addEventListener("change", function () { state[t[0]] = cb.checked; draw(); });
      l.appendChild(cb); l.appendChild(document.createTextNode(" " + t[1])); box.appendChild(l);
    });
  }

  function table() {
    const t = el("table", {});
    const head = el("tr", {});
    ["model", "statistically", "unexplained", "AIC", "p95 ΔE_ITP", "visually"].forEach(function (h) {
      head.appendChild(el("th", {}, h));
    });
    t.appendChild(head);
    D.table.forEach(function (r) {
      const tr = el("tr", {});
      const stat = r.adequate === null ? "—" : (r.adequate ? "describes the data" : "does not describe the data");
      const vis = r.visually_adequate === null ? "—" : (r.visually_adequate ? "misfit not visible" : "misfit visible");
      [r.model, stat, (100 * r.unexplained).toPrecision(3) + " %", r.aic.toPrecision(6),
        r.p95 === null ? "—" : r.p95.toPrecision(3), vis].forEach(function (v) { tr.appendChild(el("td", {}, v)); });
      t.appendChild(tr);
    });
    document.getElementById("table").appendChild(t);
    const notes = D.about ? [D.about] : [];
    if (D.decimated) {
      notes.push("dense file: the maps and curves show at most " + D.max_points_map + " and the 3-D view " +
        D.max_points_3d + " samples per incidence and channel (a reproducible random subset)");
    }
    if (D.surface_channels.length < D.channels.length) {
      notes.push("surfaces for channels " + D.surface_channels.join(", ") + " only");
    }
    if (!D.noise) { notes.push("no noise estimate: residuals are not shown in units of the noise"); }
    document.getElementById("note").textContent = notes.join("; ");
  }

  function value(y, cosO) {  // the displayed quantity: BRDF, or BRDF x cos(theta_o)
    return state.cosine ? y * cosO : y;
  }

  function radius(v, floor) {  // log: decades above the floor
    if (v === null) { return null; }
    return state.log ? Math.max(Math.log10(Math.max(v, floor)) - Math.log10(floor), 0) : Math.max(v, 0);
  }

  function xyz(theta, phi, r) {
    const t = theta * Math.PI / 180, p = phi * Math.PI / 180;
    return [r * Math.sin(t) * Math.cos(p), r * Math.sin(t) * Math.sin(p), r * Math.cos(t)];
  }

  function current() {
    const inc = D.incidences[state.inc];
    return inc.channels[state.channel] || inc.channels[Object.keys(inc.channels)[0]];
  }

  function hemisphere(c) {
    const vals = c.shown.map(function (k) { return value(c.y[k], c.cos_o[k]); });
    const top = Math.max.apply(null, vals.filter(function (v) { return v !== null; }).concat([1e-12]));
    const floor = top * 1e-3;
    const pts = c.shown.map(function (k, j) { return xyz(c.theta_o[k], c.phi[k], radius(vals[j], floor)); });
    const traces = [{
      type: "scatter3d", mode: "markers", name: "measured",
      x: pts.map(function (p) { return p[0]; }), y: pts.map(function (p) { return p[1]; }),
      z: pts.map(function (p) { return p[2]; }),
      marker: { size: 2, color: vals, colorscale: "Cividis" },
      text: c.shown.map(function (k) {
        return "θo " + c.theta_o[k] + "°, φ " + c.phi[k] + "°<br>measured " + c.y[k] + "<br>fitted (" + state.fit +
          ") " + c.fits[state.fit][k];
      }), hoverinfo: "text"
    }];
    D.fits.forEach(function (f, i) {
      const s = c.surfaces[f];
      if (!s || !state.shown[f]) { return; }
      const X = [], Y = [], Z = [];
      D.grid.theta.forEach(function (t, a) {
        const xr = [], yr = [], zr = [];
        D.grid.phi.forEach(function (p, b) {
          const cosO = Math.cos(t * Math.PI / 180);
          // capped at twice the brightest sample: a grazing peak the data do not reach would flatten the view
          const q = xyz(t, p, radius(Math.min(value(s[a * D.grid.phi.length + b], cosO), 2 * top), floor));
          xr.push(q[0]); yr.push(q[1]); zr.push(q[2]);
        });
        X.push(xr); Y.push(yr); Z.push(zr);
      });
      traces.push({ type: "surface", name: f, x: X, y: Y, z: Z, opacity: 0.35, showscale: false,
        colorscale: [[0, COLOURS[i % COLOURS.length]], [1, COLOURS[i % COLOURS.length]]], hoverinfo: "name" });
    });
    Plotly.react("hemisphere", traces, { title: { text: "the hemisphere: samples and fitted lobes", font: { size: 13 } },
      margin: { l: 0, r: 0, t: 30, b: 0 }, showlegend: false,
      scene: { aspectmode: "data", camera: { eye: { x: 1.2, y: -1.6, z: 1.0 } },
        xaxis: { title: "" }, yaxis: { title: "" }, zaxis: { title: "" } } });
  }

  function curve(c) {
    const traces = [{ type: "scatter", mode: "markers", name: "measured (within 7.5° of the plane)",
      x: c.plane.x, y: c.plane.y, marker: { size: 4, color: "#444" } }];
    D.fits.forEach(function (f, i) {
      if (!state.shown[f]) { return; }
      const band = c.bands[f];
      if (band) {
        traces.push({ type: "scatter", mode: "lines", x: c.curves[f].x, y: band[0], line: { width: 0 },
          showlegend: false, hoverinfo: "skip" });
        traces.push({ type: "scatter", mode: "lines", x: c.curves[f].x, y: band[1], fill: "tonexty",
          line: { width: 0 }, fillcolor: "rgba(0,114,178,0.25)", name: f + ": 90 % of posterior draws" });
      }
      traces.push({ type: "scatter", mode: "lines", name: f, x: c.curves[f].x, y: c.curves[f].y,
        line: { color: COLOURS[i % COLOURS.length], width: 2 } });
    });
    const inc = D.incidences[state.inc];
    Plotly.react("curve", traces, {
      title: { text: "in the plane of incidence (θi " + inc.label + "); > 0 on the mirror side", font: { size: 13 } },
      xaxis: { title: "θo (°)" }, yaxis: { title: "BRDF (1/sr)", type: state.log ? "log" : "linear" },
      margin: { l: 60, r: 10, t: 30, b: 40 }, legend: { font: { size: 10 } } });
  }

  function polarMap(id, theta, phi, colour, title, colourscale, mid, hover) {
    const x = theta.map(function (t, k) { return t * Math.cos(phi[k] * Math.PI / 180); });
    const y = theta.map(function (t, k) { return t * Math.sin(phi[k] * Math.PI / 180); });
    const marker = { size: theta.length > 3000 ? 3 : 6, color: colour, colorscale: colourscale, showscale: true };
    if (mid !== null) { marker.cmid = mid; }
    Plotly.react(id, [{ type: "scattergl", mode: "markers", x: x, y: y, marker: marker, text: hover, hoverinfo: "text" }],
      { title: { text: title, font: { size: 13 } }, margin: { l: 40, r: 10, t: 30, b: 30 },
        xaxis: { range: [-92, 92], title: "θo cos(φo − φi)" }, yaxis: { range: [-92, 92], scaleanchor: "x" } });
  }

  function residuals(c) {
    const z = c.z[state.fit];
    const values = z || c.y.map(function (v, k) { return v - c.fits[state.fit][k]; });
    const hover = c.theta_o.map(function (t, k) {
      return "θo " + t + "°, φ " + c.phi[k] + "°<br>measured " + c.y[k] + "<br>fitted " + c.fits[state.fit][k] +
        "<br>residual " + values[k] + (z ? " σ" : "");
    });
    polarMap("residuals", c.theta_o, c.phi, values, "residuals of " + state.fit + (z ? " (in units of the noise)" : ""),
      "RdBu", 0, hover);
  }

  function deltaE() {
    const v = D.visual[state.fit];
    if (!v || !v.per_incidence[state.inc]) {
      Plotly.react("delta_e", [], { title: { text: "no visual verdict for " + state.fit, font: { size: 13 } } });
      return;
    }
    const p = v.per_incidence[state.inc];
    polarMap("delta_e", p.theta_o, p.phi, p.de, "ΔE_ITP of " + state.fit + " (p95 " + v.p95.toPrecision(3) +
      ", threshold " + v.threshold.toPrecision(3) + ")", "Cividis", null,
      p.de.map(function (d, k) { return "θo " + p.theta_o[k] + "°, φ " + p.phi[k] + "°<br>ΔE_ITP " + d; }));
  }

  function draw() {
    document.getElementById("incidence-label").textContent = " " + D.incidences[state.inc].label;
    const c = current();
    hemisphere(c);
    curve(c);
    residuals(c);
    deltaE();
  }

  controls();
  table();
  draw();
})();
