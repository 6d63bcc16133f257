// The clip player advances on the clock it is given (the page gives the physics' simulated time),
// not on the wall clock: in a page slowed down with ?timescale a clip must play at the simulation's pace.
import { readFileSync } from 'node:fs';
import { expect, test } from 'vitest';
import { restPose } from '../../src/actor/pose';
import { parseSkeletonText } from '../../src/core/skeleton';
import { parseClipText } from '../../src/playback/clip';
import { ClipPlayer } from '../../src/playback/player';

const read = (p: string) => readFileSync(new URL(p, import.meta.url), 'utf8');
const skel = parseSkeletonText(read('../../public/models/skeleton.json'), 'skeleton.json');
const clip = parseClipText(read('../../public/clips/wave.json'), 'wave.json', skel);

test('a clip plays on its clock: 1 s of clock is 1 s of clip, however little wall time passed', () => {
  let t = 100;
  const player = new ClipPlayer(clip, skel, new Float64Array(skel.nJoints * 3), () => t);
  const pose = restPose(skel);
  player.update(0.1, pose);
  expect(player.time).toBe(0);
  t += 1;
  player.update(0.1, pose);
  expect(player.time).toBeCloseTo(1, 9);
  t -= 0.5; // a clock that steps back (a restarted physics worker) does not rewind the clip
  player.update(0.1, pose);
  expect(player.time).toBeCloseTo(1, 9);
  t += player.duration;
  player.update(0.1, pose);
  expect(player.done).toBe(true);
});
