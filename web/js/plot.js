// A small SVG plot of μ against distance, with the applicator on/off as a band under it
// (the layout of the report's Figure 3.5). No chart library. Distances in the page's units.
import { UNITS } from "./display.js";

const NS = "http://www.w3.org/2000/svg";
function el(name, attrs = {}, parent = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (parent) parent.appendChild(e);
  return e;
}

/**
 * Draw into `svg`. `samples` are {distance_m, mu, applicator_on}; `threshold` the μ line.
 * Returns the number of points drawn.
 */
export function plotMuProfile(svg, samples, { threshold = 0.4, colorOf = () => "#333" } = {}) {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const W = svg.clientWidth || 800;
  const H = svg.clientHeight || 220;
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const m = { l: 44, r: 12, t: 10, b: 58 };
  const bandH = 14;
  const plotH = H - m.t - m.b;
  if (!samples.length) {
    el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", fill: "#666" }, svg).textContent = "No observations in this run.";
    return 0;
  }
  const maxD = Math.max(1, samples[samples.length - 1].distance_m);
  const maxMu = Math.max(1.0, ...samples.map((s) => s.mu ?? 0));
  const x = (d) => m.l + (d / maxD) * (W - m.l - m.r);
  const y = (mu) => m.t + plotH - (mu / maxMu) * plotH;

  const axis = el("g", { class: "axis" }, svg);
  for (let v = 0; v <= maxMu + 1e-9; v += 0.2) {
    el("line", { x1: m.l, x2: W - m.r, y1: y(v), y2: y(v), stroke: "#e3e7ea" }, axis);
    el("text", { x: m.l - 6, y: y(v) + 4, "text-anchor": "end" }, axis).textContent = v.toFixed(1);
  }
  // ticks in the long unit (mi, km) for a long run, else the short one (ft, m)
  const { unit, m_per: mPer } = maxD >= UNITS.long_from_m ? UNITS.long : UNITS.short;
  const step = niceStep(maxD / mPer / 8);
  const decimals = Math.max(0, -Math.floor(Math.log10(step)));
  for (let v = 0; v * mPer <= maxD + 1e-9; v += step) {
    el("text", { x: x(v * mPer), y: H - 6, "text-anchor": "middle", class: "tick-d" }, axis).textContent = `${v.toFixed(decimals)} ${unit}`;
  }
  el("text", { x: 12, y: m.t + plotH / 2, transform: `rotate(-90 12 ${m.t + plotH / 2})`, "text-anchor": "middle" }, axis).textContent = "μ";

  // threshold
  el("line", { x1: m.l, x2: W - m.r, y1: y(threshold), y2: y(threshold), stroke: "#b00020", "stroke-dasharray": "5 4" }, svg);
  el("text", { x: W - m.r - 4, y: y(threshold) - 4, "text-anchor": "end", fill: "#b00020", "font-size": 11 }, svg).textContent = `threshold ${threshold}`;

  // μ line, coloured per stretch
  const pts = samples.filter((s) => s.mu !== null && s.mu !== undefined);
  for (let i = 1; i < pts.length; i++) {
    el("line", {
      x1: x(pts[i - 1].distance_m), y1: y(pts[i - 1].mu), x2: x(pts[i].distance_m), y2: y(pts[i].mu),
      stroke: colorOf(pts[i].mu), "stroke-width": 2,
    }, svg);
  }
  // applicator band
  const bandY = m.t + plotH + 12;
  el("rect", { x: m.l, y: bandY, width: W - m.l - m.r, height: bandH, fill: "#eef1f3" }, svg);
  let start = null;
  samples.forEach((s, i) => {
    const on = Boolean(s.applicator_on);
    if (on && start === null) start = s.distance_m;
    const last = i === samples.length - 1;
    if (start !== null && (!on || last)) {
      const end = on ? s.distance_m : samples[i - 1]?.distance_m ?? s.distance_m;
      el("rect", { x: x(start), y: bandY, width: Math.max(1, x(end) - x(start)), height: bandH, fill: "#d7191c", class: "applicator-on" }, svg);
      start = null;
    }
  });
  el("text", { x: m.l - 6, y: bandY + 11, "text-anchor": "end", "font-size": 10, fill: "#5b6570" }, svg).textContent = "appl.";
  return pts.length;
}

function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw > 0 ? raw : 1));
  for (const f of [1, 2, 5, 10]) if (raw <= f * p) return f * p;
  return 10 * p;
}
