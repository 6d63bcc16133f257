/**
 * Heads-up display: frame and physics timings, contacts, resets, the tracker
 * (policy or PD + root assist) and the assist setting, and the planner's figures
 * (plan ms, plan age, DDIM steps, mode).
 */

import type { Tracker } from '../core/protocol';

export interface HudFigures {
  fps: number;
  frameMs: number;
  physicsMs: number;
  simTime: number;
  contactsReactorActor: number;
  contactsReactorFloor: number;
  resets: number;
  restarts: number;
  mode: string;
  /** what tracked the last control step, e.g. 'policy 0.4 ms', 'PD + assist' */
  tracking: string;
}

export interface PlannerFigures {
  /** wall ms per plan (request to arrival), recent p50 / p95 */
  msP50: number | null;
  msP95: number | null;
  /** s since the followed plan's history ended */
  planAge: number | null;
  /** DDIM steps and stride in use */
  steps: number | null;
  stride: number | null;
  mode: string;
}

export const PLANNER_SLOTS = ['planner ms', 'plan age', 'steps', 'mode'] as const;
export type PlannerSlot = (typeof PLANNER_SLOTS)[number];

export class Hud {
  readonly el = document.createElement('div');
  private readonly cells = new Map<string, HTMLElement>();
  readonly assist: HTMLInputElement;
  readonly tracker: HTMLSelectElement;

  constructor(parent: HTMLElement, assist: number, onAssist: (v: number) => void, tracker: Tracker, onTracker: (t: Tracker) => void) {
    this.el.className = 'hud';
    this.el.dataset.testid = 'hud';
    const section = (title: string) => {
      const h = document.createElement('h2');
      h.textContent = title;
      this.el.appendChild(h);
    };
    const row = (key: string, label = key) => {
      const r = document.createElement('div');
      r.className = 'row';
      const a = document.createElement('span'), b = document.createElement('span');
      a.textContent = label;
      b.textContent = '—';
      b.dataset.slot = key;
      r.append(a, b);
      this.el.appendChild(r);
      this.cells.set(key, b);
    };
    section('frame');
    row('fps');
    row('frameMs', 'main-thread ms');
    row('mode');
    section('physics');
    row('physicsMs', 'ms / step');
    row('simTime', 'sim time');
    row('contacts', 'contacts (actor / floor)');
    row('resets', 'resets / restarts');
    row('tracker', 'tracking');
    const pick = document.createElement('label');
    pick.textContent = 'tracker ';
    this.tracker = document.createElement('select');
    this.tracker.setAttribute('aria-label', 'tracker');
    for (const [v, text] of [['policy', 'policy (no assist)'], ['pd', 'PD + root assist']]) {
      const o = document.createElement('option');
      Object.assign(o, { value: v, textContent: text });
      this.tracker.appendChild(o);
    }
    this.tracker.value = tracker;
    this.tracker.addEventListener('change', () => onTracker(this.tracker.value as Tracker));
    pick.appendChild(this.tracker);
    this.el.appendChild(pick);
    const label = document.createElement('label');
    label.textContent = 'root assist ';
    const out = document.createElement('span');
    this.assist = document.createElement('input');
    Object.assign(this.assist, { type: 'range', min: '0', max: '1', step: '0.05', value: String(assist) });
    this.assist.setAttribute('aria-label', 'root assist');
    out.textContent = assist.toFixed(2);
    this.assist.addEventListener('input', () => {
      out.textContent = Number(this.assist.value).toFixed(2);
      onAssist(Number(this.assist.value));
    });
    label.append(out, this.assist);
    this.el.appendChild(label);
    section('planner');
    for (const s of PLANNER_SLOTS) row(`planner:${s}`, s);
    parent.appendChild(this.el);
  }

  update(f: HudFigures): void {
    const set = (k: string, v: string) => {
      const c = this.cells.get(k)!;
      if (c.textContent !== v) c.textContent = v;
    };
    set('fps', f.fps.toFixed(0));
    set('frameMs', f.frameMs.toFixed(2));
    set('mode', f.mode);
    set('physicsMs', f.physicsMs.toFixed(2));
    set('simTime', `${f.simTime.toFixed(1)} s`);
    set('contacts', `${f.contactsReactorActor} / ${f.contactsReactorFloor}`);
    set('resets', `${f.resets} / ${f.restarts}`);
    set('tracker', f.tracking);
  }

  /** Fills one of the planner slots. */
  setPlanner(slot: PlannerSlot, text: string): void {
    const c = this.cells.get(`planner:${slot}`)!;
    if (c.textContent !== text) c.textContent = text;
  }

  /** The planner figures; null values show "—". */
  updatePlanner(f: PlannerFigures): void {
    const dash = (v: number | null, fmt: (v: number) => string) => (v === null ? '—' : fmt(v));
    this.setPlanner('planner ms', dash(f.msP50, (v) => `${v.toFixed(0)} (p95 ${f.msP95!.toFixed(0)})`));
    this.setPlanner('plan age', dash(f.planAge, (v) => `${(1000 * v).toFixed(0)} ms`));
    this.setPlanner('steps', dash(f.steps, (v) => `${v} / stride ${f.stride}`));
    this.setPlanner('mode', f.mode);
  }
}
