// A minute of puppeting, shared by the policy's quality gate (policy.test.mjs) and the stream recorder
// (bench/record-stream.mjs --puppet): the actor walks about, gestures, offers a hand and walks into the reactor.
/** The script, by sim time (s): what the actor does. */
export const SCRIPT = [
  [0, (h) => h.walkTo(0.6, 1.4)],
  [4, (h) => h.playGesture('wave')],
  [9, (h) => h.walkTo(-0.5, 1.6)],
  [14, (h) => h.setHandTarget('right', null)],
  [16, (h) => h.walkTo(0, 1.0)],
  [20, (h) => h.playGesture('offer')],
  // into the reactor wherever it stands (its pelvis), a push: the reactor may have walked off its start
  [26, (h) => h.walkTo(h.state().reactor.joints[0][0], h.state().reactor.joints[0][2])],
  [34, (h) => h.walkTo(0.3, 1.5)],
  [40, (h) => h.playGesture('push')],
  [46, (h) => h.walkTo(-0.8, 1.2)],
  [52, (h) => h.walkTo(0, 1.5)],
];

/** Runs in the page: each step as a function of window.humanx (the script's functions, sent as text). */
export const scriptText = () => SCRIPT.map(([t, f]) => [t, f.toString()]);
