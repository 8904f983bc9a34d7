// A run: its track coloured by μ, μ against distance with the applicator under it, exports.
import { api } from "./api.js";
import { paths } from "./paths.js";
import { escapeHtml, fmtTime, makeMap, renderHeader, say } from "./common.js";
import { MU_THRESHOLD, fmtLength, legendControl, muColor } from "./display.js";
import { plotMuProfile } from "./plot.js";

renderHeader("map");
const runId = Number(location.pathname.split("/").filter(Boolean)[1]);
const statusEl = document.getElementById("run-status");
const map = makeMap("map");
map.setView([45.0, -93.2], 12);
legendControl().addTo(map);
const renderer = L.canvas();

document.querySelectorAll("#exports a").forEach((a) => {
  a.href = paths.runExport(runId, a.dataset.format);
  a.setAttribute("aria-label", `Download run ${runId} as ${a.textContent}`);
});
document.getElementById("report-link").href = paths.runReport(runId);

/** Samples {lat, lon, mu, applicator_on, t, distance_m} from the track GeoJSON. */
export function samplesFromTrack(track) {
  const feats = track?.features ?? [];
  const out = [];
  const points = feats.filter((f) => f.geometry?.type === "Point");
  if (points.length) {
    for (const f of points) {
      const [lon, lat] = f.geometry.coordinates;
      out.push({ lat, lon, ...f.properties });
    }
  } else {
    // one LineString with per-vertex arrays in its properties (a μ profile)
    const line = feats.find((f) => f.geometry?.type === "LineString") ?? track;
    const p = line?.properties?.coordinateProperties ?? line?.properties ?? {};
    (line?.geometry?.coordinates ?? []).forEach((c, i) => out.push({
      lon: c[0], lat: c[1], mu: p.mu?.[i], applicator_on: p.applicator_on?.[i], t: p.t?.[i], distance_m: p.distance_m?.[i],
    }));
  }
  let d = 0;
  out.forEach((s, i) => {
    if (s.distance_m === undefined || s.distance_m === null) {
      if (i > 0) d += L.CRS.Earth.distance(L.latLng(out[i - 1].lat, out[i - 1].lon), L.latLng(s.lat, s.lon));
      s.distance_m = d;
    }
  });
  return out;
}

async function load() {
  try {
    const [run, track] = await Promise.all([api(paths.run(runId)), api(paths.runTrack(runId))]);
    const samples = samplesFromTrack(track);
    for (let i = 1; i < samples.length; i++) {
      const a = samples[i - 1];
      const b = samples[i];
      L.polyline([[a.lat, a.lon], [b.lat, b.lon]], { renderer, color: muColor(b.mu), weight: 5 }).addTo(map);
    }
    if (samples.length) map.fitBounds(L.latLngBounds(samples.map((s) => [s.lat, s.lon])).pad(0.1));
    const low = samples.filter((s) => s.mu < MU_THRESHOLD).length;
    const facts = [
      ["truck", escapeHtml(run.truck_name ?? run.truck_id)],
      ["run", escapeHtml(run.client_run_id ?? run.id)],
      ["started", fmtTime(run.started_at)],
      ["length", fmtLength(samples.at(-1)?.distance_m ?? 0)],
      ["observations", String(samples.length)],
      [`below μ ${MU_THRESHOLD}`, samples.length ? `${Math.round((100 * low) / samples.length)} %` : "–"],
    ];
    document.getElementById("run-facts").innerHTML = facts.map(([k, v]) => `<div><dt>${k}</dt><dd>${v}</dd></div>`).join("");
    document.title = `Run ${run.client_run_id ?? run.id} · frictionmap`;
    current = samples;
    replot();
    document.body.dataset.ready = "true";
  } catch (err) {
    say(statusEl, `Could not load this run: ${err.message}`, "error");
    document.body.dataset.ready = "error";
  }
}
let current = [];
function replot() {
  const drawn = plotMuProfile(document.getElementById("plot"), current, { threshold: MU_THRESHOLD, colorOf: muColor });
  document.body.dataset.plotted = String(drawn);
}
let resizeTimer = null;
window.addEventListener("resize", () => { clearTimeout(resizeTimer); resizeTimer = setTimeout(replot, 200); });
load();
