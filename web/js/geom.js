// Geometry along a route in a local metric plane (equirectangular about the route's start;
// good to well under 1 % over a plow route's few tens of km). Distances in metres.

const R = 6371008.8;
const RAD = Math.PI / 180;

export class RouteLine {
  /** @param {Array<[number, number]>} latlngs  the route's vertices [lat, lon] */
  constructor(latlngs) {
    this.latlngs = latlngs;
    this.lat0 = latlngs.length ? latlngs[0][0] : 0;
    this.lon0 = latlngs.length ? latlngs[0][1] : 0;
    this.kx = Math.cos(this.lat0 * RAD) * R * RAD;
    this.ky = R * RAD;
    this.xy = latlngs.map(([lat, lon]) => [(lon - this.lon0) * this.kx, (lat - this.lat0) * this.ky]);
    this.cum = [0];
    for (let i = 1; i < this.xy.length; i++) {
      this.cum.push(this.cum[i - 1] + Math.hypot(this.xy[i][0] - this.xy[i - 1][0], this.xy[i][1] - this.xy[i - 1][1]));
    }
  }

  get length_m() { return this.cum[this.cum.length - 1] ?? 0; }

  toXY([lat, lon]) { return [(lon - this.lon0) * this.kx, (lat - this.lat0) * this.ky]; }
  toLatLng([x, y]) { return [this.lat0 + y / this.ky, this.lon0 + x / this.kx]; }

  /** The nearest point of the route: {along_m, offset_m, latlng}. */
  project(latlng) {
    const [px, py] = this.toXY(latlng);
    let best = { along_m: 0, offset_m: Infinity, latlng: this.latlngs[0] };
    for (let i = 1; i < this.xy.length; i++) {
      const [ax, ay] = this.xy[i - 1];
      const [bx, by] = this.xy[i];
      const dx = bx - ax;
      const dy = by - ay;
      const L2 = dx * dx + dy * dy;
      const t = L2 ? Math.max(0, Math.min(1, ((px - ax) * dx + (py - ay) * dy) / L2)) : 0;
      const qx = ax + t * dx;
      const qy = ay + t * dy;
      const d = Math.hypot(px - qx, py - qy);
      if (d < best.offset_m) best = { along_m: this.cum[i - 1] + t * Math.sqrt(L2), offset_m: d, latlng: this.toLatLng([qx, qy]) };
    }
    return best;
  }

  /** The point at `along_m` metres from the start. */
  pointAt(along_m) {
    const s = Math.max(0, Math.min(this.length_m, along_m));
    let i = 1;
    while (i < this.cum.length - 1 && this.cum[i] < s) i++;
    const seg = this.cum[i] - this.cum[i - 1];
    const t = seg ? (s - this.cum[i - 1]) / seg : 0;
    const [ax, ay] = this.xy[i - 1];
    const [bx, by] = this.xy[i] ?? this.xy[i - 1];
    return this.toLatLng([ax + t * (bx - ax), ay + t * (by - ay)]);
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
