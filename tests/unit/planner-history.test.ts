import { describe, expect, it } from 'vitest';
import { trustPlan } from '../../src/planner/history';

// three joints, pelvis first (Y-up)
const plan = [0, 1, 0, 0.1, 1.5, 0, -0.2, 0.5, 0.3];
/** the plan's pose moved by (dx, dz) over the floor, its pelvis sunk by `sag` and an arm off by `arm` */
const body = (dx: number, dz: number, sag = 0, arm = 0) =>
  Float64Array.from(plan.map((v, i) => v + (i % 3 === 0 ? dx : i % 3 === 2 ? dz : i === 1 ? -sag : 0) + (i === 6 ? arm : 0)));

describe('trustPlan: the planner sees its own plan, moved to where the body is', () => {
  it('a body within the deadband of its plan: the plan exactly (sag and arm error ignored)', () => {
    const sim = body(0.06, 0.05, 0.2, 0.3);
    expect(trustPlan(sim, plan, 0.1)).toBe(0);
    expect([...sim]).toEqual(plan);
  });

  it('displaced beyond twice the deadband: the plan\'s posture at the body\'s place', () => {
    const sim = body(0.3, -0.2, 0.25);
    expect(trustPlan(sim, plan, 0.1)).toBe(1);
    const want = body(0.3, -0.2);
    for (let i = 0; i < plan.length; i++) expect(sim[i]).toBeCloseTo(want[i], 12);
  });

  it('in between: a share of the displacement that grows with it', () => {
    const sim = body(0.15, 0); // α = 0.15 / 0.1 − 1 = 0.5
    expect(trustPlan(sim, plan, 0.1)).toBeCloseTo(0.5, 12);
    const want = body(0.075, 0);
    for (let i = 0; i < plan.length; i++) expect(sim[i]).toBeCloseTo(want[i], 12);
  });

  it('deadband 0: the simulated body as it is (the paper\'s literal loop)', () => {
    const sim = body(0.01, 0.02, 0.1, 0.2), want = [...sim];
    expect(trustPlan(sim, plan, 0)).toBe(1);
    expect([...sim]).toEqual(want);
  });
});
