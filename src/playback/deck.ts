/**
 * The actor clip being played, if any: loads bundled clips by name, any clip by
 * URL, or the text of a dropped file, and places each at the reactor as it
 * stands when playback starts (see ClipPlayer).
 */

import type { Skeleton } from '../core/skeleton';
import { parseClipText, type ActorClip } from './clip';
import { type ClipEntry, fetchClip, fetchClipIndex } from './library';
import { ClipPlayer } from './player';

export interface ClipInfo {
  name: string;
  kind: string;
  frames: number;
  duration: number;
  time: number;
  loop: boolean;
  done: boolean;
}

export class ClipDeck {
  player: ClipPlayer | null = null;
  entries: ClipEntry[] = [];
  private name = '';
  private index: Promise<ClipEntry[]> | null = null;

  constructor(
    private readonly skel: Skeleton,
    /** folder of the bundled clips and their index.json */
    private readonly base: string,
    /** the reactor's joint positions now, where a clip is placed */
    private readonly reactorJoints: () => ArrayLike<number>,
    /** the seconds clips play on: the physics' simulated time */
    private readonly clock: () => number,
  ) {}

  loadIndex(): Promise<ClipEntry[]> {
    this.index ??= fetchClipIndex(this.base).catch(() => []).then((list) => (this.entries = list));
    return this.index;
  }

  /** A bundled clip by name, or any clip URL. */
  async play(nameOrUrl: string, loop = false): Promise<ClipInfo> {
    await this.loadIndex();
    const entry = this.entries.find((c) => c.name === nameOrUrl);
    const clip = await fetchClip(entry ? this.base + entry.file : nameOrUrl, this.skel);
    return this.start(entry?.name ?? nameOrUrl, clip, loop);
  }

  /** A clip given as JSON text (a dropped file); throws ClipError naming `name`. */
  playText(name: string, text: string, loop = false): ClipInfo {
    return this.start(name, parseClipText(text, name, this.skel), loop);
  }

  stop(): void {
    this.player = null;
  }

  info(): ClipInfo | null {
    const p = this.player;
    if (!p) return null;
    return { name: this.name, kind: p.clip.kind, frames: p.clip.frames, duration: p.duration, time: p.time, loop: p.loop, done: p.done };
  }

  private start(name: string, clip: ActorClip, loop: boolean): ClipInfo {
    this.player = new ClipPlayer(clip, this.skel, this.reactorJoints(), this.clock, loop);
    this.name = name;
    return this.info()!;
  }
}
