// Display constants served by the server in the page config (domain/display.py and
// domain/units.py): the μ classes and their names and colours, segment kind labels, and
// the unit system (US customary by default, metric as the FRICTIONMAP_UNITS setting).
import { config } from "./api.js";

const D = config.display ?? {};
export const MU_THRESHOLD = Number(D.mu_threshold ?? config.mu_threshold ?? 0.4);
export const NO_DATA_COLOR = D.no_data_color ?? "#9aa0a6";
/** Best grip first; ``min`` is -Infinity for the last class. */
export const MU_CLASSES = (D.mu_classes ?? []).map((c) => ({ ...c, min: c.min_mu ?? -Infinity }));
export const SEGMENT_LABELS = D.segment_labels ?? {};
export const POINT_KINDS = new Set(D.point_kinds ?? []);
const U = D.units ?? { short: { unit: "m", m_per: 1 }, long: { unit: "km", m_per: 1000 }, long_from_m: 1000, speed: { unit: "km/h", mps_per: 1 / 3.6 } };
export const UNITS = U;

export function muClass(mu) {
  if (mu === null || mu === undefined || Number.isNaN(Number(mu))) return null;
  return MU_CLASSES.find((c) => mu >= c.min) ?? null;
}
export function muColor(mu) {
  return muClass(mu)?.color ?? NO_DATA_COLOR;
}

/** A length in the page's units: feet/metres when short, miles/kilometres when long. */
export function fmtLength(m) {
  if (m === null || m === undefined || Number.isNaN(Number(m))) return "–";
  if (Math.abs(m) >= U.long_from_m) return `${(m / U.long.m_per).toFixed(2)} ${U.long.unit}`;
  return `${Math.round(m / U.short.m_per)} ${U.short.unit}`;
}
/** Distance in the short unit (the editor's inputs) and back. */
export const toShort = (m) => m / U.short.m_per;
export const fromShort = (v) => v * U.short.m_per;
export const SHORT_UNIT = U.short.unit;
export const LONG_UNIT = U.long.unit;
export const toLong = (m) => m / U.long.m_per;
export function fmtSpeed(mps) {
  if (mps === null || mps === undefined) return "–";
  return `${Math.round(mps / U.speed.mps_per)} ${U.speed.unit}`;
}

/** The map legend: μ classes by name, no data, treatment, spots; older readings fade. */
export function legendControl({ treated = false } = {}) {
  const ctl = L.control({ position: "bottomright" });
  ctl.onAdd = () => {
    const div = L.DomUtil.create("div", "legend");
    div.setAttribute("role", "group");
    div.setAttribute("aria-label", "Legend");
    const rows = MU_CLASSES.map((c, i) => {
      const hi = i === 0 ? null : MU_CLASSES[i - 1].min;
      const range = c.min === -Infinity ? `μ < ${hi.toFixed(2)}` : (hi === null ? `μ ≥ ${c.min.toFixed(2)}` : `μ ${c.min.toFixed(2)} – ${hi.toFixed(2)}`);
      return `<div data-class="${c.key}"><span class="sw mu-${c.key}" style="background:${c.color}"></span>${c.label} <span class="muted">${range}</span></div>`;
    }).join("");
    // folded on a phone or a short screen (the 800×480 panel), so that the legend does not
    // cover the map; a tap opens it
    const open = !window.matchMedia("(max-width: 600px), (max-height: 600px)").matches;
    div.innerHTML = `<details${open ? " open" : ""}><summary><h3>Road friction μ</h3></summary>${rows}
      <div data-class="none"><span class="sw" style="background:${NO_DATA_COLOR}"></span>no data in this window</div>
      <div class="muted">older readings are drawn fainter</div>
      ${treated ? '<div><span class="sw treated"></span>material landed</div>' : ""}
      <div><span class="sw segment"></span>treatment segment</div>
      <div><span class="sw spot"></span>untreated slippery spot</div></details>`;
    L.DomEvent.disableClickPropagation(div);
    L.DomEvent.disableScrollPropagation(div);
    return div;
  };
  return ctl;
}
