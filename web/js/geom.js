// Metres along a route, defined once for the server, the truck and this editor
// (domain/route_metric.py says it in full; the steps below are the same):
// - the route's length is the sum of its segments' geodesic lengths on WGS 84
//   (geographiclib-geodesic here, pyproj's Geod there: both Karney's algorithm);
// - a point's position along it is found on the nearest segment, in a plane local to that
//   segment (x = Δlon·cos(mean lat)·k, y = Δlat·k about its first vertex): the length of
//   the segments before plus the fraction at the foot of the perpendicular times the
//   segment's geodesic length. The foot at fraction t is a + t·(b − a) in lat/lon.
// Needs /static/vendor/geographiclib/geographiclib-geodesic.min.js loaded first (global
// `geodesic`).

const R = 6371008.8;
const RAD = Math.PI / 180;
const M_PER_DEG = R * RAD;

function wgs84() {
  const g = globalThis.geodesic;
  if (!g) throw new Error("geographiclib-geodesic is not loaded (vendor/geographiclib)");
  return g.Geodesic.WGS84;
}

export class RouteLine {
  /** @param {Array<[number, number]>} latlngs  the route's vertices [lat, lon] */
  constructor(latlngs) {
    this.latlngs = latlngs;
    const geod = latlngs.length > 1 ? wgs84() : null;
    this.seg = [];
    this.cos = [];
    this.cum = [0];
    for (let i = 1; i < latlngs.length; i++) {
      const [lat0, lon0] = latlngs[i - 1];
      const [lat1, lon1] = latlngs[i];
      const s12 = geod.Inverse(lat0, lon0, lat1, lon1).s12;
      this.seg.push(s12);
      this.cos.push(Math.cos(((lat0 + lat1) / 2) * RAD));
      this.cum.push(this.cum[i - 1] + s12);
    }
  }

  get length_m() { return this.cum[this.cum.length - 1] ?? 0; }

  /** The nearest point of the route: {along_m, offset_m, latlng}. */
  project([lat, lon]) {
    if (this.latlngs.length < 2) {
      const [la, lo] = this.latlngs[0] ?? [lat, lon];
      return { along_m: 0, offset_m: Math.hypot((lon - lo) * Math.cos(lat * RAD), lat - la) * M_PER_DEG, latlng: [la, lo] };
    }
    let best = null;
    for (let i = 0; i < this.seg.length; i++) {
      const [alat, alon] = this.latlngs[i];
      const [blat, blon] = this.latlngs[i + 1];
      const c = this.cos[i];
      const dx = (blon - alon) * c;
      const dy = blat - alat;
      const px = (lon - alon) * c;
      const py = lat - alat;
      const L2 = dx * dx + dy * dy;
      const t = L2 > 0 ? Math.max(0, Math.min(1, (px * dx + py * dy) / L2)) : 0;
      const d = Math.hypot(px - t * dx, py - t * dy);
      if (best === null || d < best.d) best = { d, i, t };
    }
    const { d, i, t } = best;
    const [alat, alon] = this.latlngs[i];
    const [blat, blon] = this.latlngs[i + 1];
    return {
      along_m: this.cum[i] + t * this.seg[i],
      offset_m: d * M_PER_DEG,
      latlng: [alat + t * (blat - alat), alon + t * (blon - alon)],
    };
  }

  /** The point at `along_m` metres from the start. */
  pointAt(along_m) {
    if (this.latlngs.length < 2) return this.latlngs[0];
    const s = Math.max(0, Math.min(this.length_m, along_m));
    let i = 0;
    while (i < this.seg.length - 1 && this.cum[i + 1] <= s) i++;
    const t = this.seg[i] > 0 ? (s - this.cum[i]) / this.seg[i] : 0;
    const [alat, alon] = this.latlngs[i];
    const [blat, blon] = this.latlngs[i + 1];
    return [alat + t * (blat - alat), alon + t * (blon - alon)];
  }

  /** The stretch of the route between two distances, as [lat, lon] vertices. */
  slice(start_m, end_m) {
    const a = Math.max(0, Math.min(start_m, end_m));
    const b = Math.min(this.length_m, Math.max(start_m, end_m));
    const out = [this.pointAt(a)];
    for (let i = 0; i < this.cum.length; i++) if (this.cum[i] > a && this.cum[i] < b) out.push(this.latlngs[i]);
    out.push(this.pointAt(b));
    return out;
  }
}
