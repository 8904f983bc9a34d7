// Material in the fleet figures: what the fleet laid in the window, on what road, and what
// it saved against an always-on applicator (the figures' `material`, server/services/
// material.py), in the page's mass unit (lb by default); and the links to the material CSV
// and the printable shift report (proof of treatment) for the same window.
import { qs } from "./api.js";
import { paths } from "./paths.js";
import { UNITS } from "./display.js";

const MASS = UNITS.mass ?? { unit: "kg", kg_per: 1 };

/** A mass of material in the page's unit: whole units from 100 on, else one decimal. */
export function fmtMass(kg) {
  if (kg === null || kg === undefined) return "–";
  const v = kg / MASS.kg_per;
  return `${Math.abs(v) >= 100 ? Math.round(v).toLocaleString("en-US") : v.toFixed(1)} ${MASS.unit}`;
}

export function drawMaterial(m) {
  const set = (k, v) => { const el = document.querySelector(`[data-fig="${k}"]`); if (el) el.textContent = v; };
  const tooMany = document.getElementById("material-too-many");
  if (tooMany) tooMany.hidden = Boolean(m);
  if (!m) {  // the server did not count this window (too many runs): no old numbers either
    for (const k of ["material", "material_low", "material_segments", "material_waste", "material_saved"]) set(k, "–");
    return;
  }
  set("material", fmtMass(m.material_kg));
  set("material_low", fmtMass(m.on_low_mu_kg));
  set("material_segments", fmtMass(m.on_segments_kg));
  set("material_waste", fmtMass(m.waste_kg));
  set("material_saved", m.saved_share === null ? "–" : `${fmtMass(m.saved_kg)} (${Math.round(m.saved_share * 100)} %)`);
  const note = document.getElementById("material-unrated");
  if (note) note.hidden = !(m.unrated_lane_km > 0);
}

/** The material CSV and shift report links follow the window. */
export function materialLinks(params) {
  const win = { since: params.since, until: params.until };
  const csv = document.getElementById("material-csv");
  const report = document.getElementById("shift-report-link");
  if (csv) csv.href = paths.materialCsv + qs(win);
  if (report) report.href = paths.shiftReport + qs(win);
}
