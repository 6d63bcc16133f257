import { describe, expect, it } from 'vitest';
import { trustPlan } from '../../src/planner/history';

/** A 3-joint frame shifted by d along x from `base`. */
const frame = (base: number[], d: number) => Float64Array.from(base.map((v, i) => (i % 3 === 0 ? v + d : v)));
const plan = [0, 1, 0, 0.1, 1.5, 0, -0.2, 0.5, 0.3];

describe('trustPlan: the planner sees its own plan until the body departs from it', () => {
  it('within the deadband: the plan, exactly', () => {
    const sim = frame(plan, 0.06);
    expect(trustPlan(sim, plan, 0.1)).toBe(0);
    expect([...sim]).toEqual(plan);
  });

  it('beyond twice the deadband: the simulated body, unchanged', () => {
    const sim = frame(plan, 0.35), want = [...sim];
    expect(trustPlan(sim, plan, 0.1)).toBe(1);
    expect([...sim]).toEqual(want);
  });

  it('in between: a blend that grows with the largest joint distance (one joint is enough)', () => {
    const sim = Float64Array.from(plan);
    sim[6] += 0.15; // one joint 0.15 m off: α = 0.15 / 0.1 − 1 = 0.5
    expect(trustPlan(sim, plan, 0.1)).toBeCloseTo(0.5, 12);
    expect(sim[6]).toBeCloseTo(plan[6] + 0.075, 12);
    expect(sim[0]).toBe(plan[0]);
  });

  it('deadband 0: always the simulated body (the paper\'s literal loop)', () => {
    const sim = frame(plan, 0.01), want = [...sim];
    expect(trustPlan(sim, plan, 0)).toBe(1);
    expect([...sim]).toEqual(want);
  });
});
