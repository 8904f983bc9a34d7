// The supervisor's time window: the last hour, this shift, the last day or a chosen storm.

/** Shifts start at 06:00 and 18:00 local time (a 12-hour winter-maintenance shift). */
export const SHIFT_STARTS_H = [6, 18];

export function shiftStart(now = new Date()) {
  const d = new Date(now);
  const h = d.getHours();
  const starts = SHIFT_STARTS_H.filter((s) => s <= h);
  if (starts.length) {
    d.setHours(starts[starts.length - 1], 0, 0, 0);
  } else {
    d.setDate(d.getDate() - 1);
    d.setHours(SHIFT_STARTS_H[SHIFT_STARTS_H.length - 1], 0, 0, 0);
  }
  return d;
}

/**
 * A live window's start moves in steps of 5 minutes, not with every tick of the clock:
 * the refreshes within one step ask the very same question (same `since`, no `until`), so
 * the server answers 304 Not Modified by its ETag while no new data came in. The window is
 * at most one step longer than its name says.
 */
export const LIVE_STEP_MS = 5 * 60e3;

/** The last whole step at or before t (a Date or milliseconds). */
export function floorToStep(t, stepMs = LIVE_STEP_MS) {
  return new Date(Math.floor(Number(t) / stepMs) * stepMs);
}

/** {since, until} Dates of a window; until = null means "up to now" (live). */
export function windowRange(kind, stormFrom, stormTo, now = new Date()) {
  switch (kind) {
    case "hour": return { since: floorToStep(now - 3600e3), until: null };
    case "day": return { since: floorToStep(now - 86400e3), until: null };
    case "storm": {
      const since = stormFrom ? new Date(stormFrom) : floorToStep(now - 86400e3);
      const until = stormTo ? new Date(stormTo) : null;
      return { since, until };
    }
    default: return { since: shiftStart(now), until: null };
  }
}

/** A value for <input type="datetime-local"> (local time, minutes). */
export function toLocalInput(d) {
  const pad = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())}T${pad(d.getHours())}:${pad(d.getMinutes())}`;
}
