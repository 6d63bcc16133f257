"""`humanx` command line: one entry point, one subcommand per job."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
MODELS_DIR = REPO_ROOT / "public" / "models"
POLICY_EVAL_JSON = Path("docs/results/policy-eval.json")


class UserError(Exception):
    """A problem with the user's input: printed as one line, exit status 2."""


def cmd_body(args: argparse.Namespace) -> None:
    from .body.model_files import write_model_files

    if not 1.2 <= args.height <= 2.2:
        raise UserError(f"--height {args.height} is outside 1.2-2.2 m")
    xml, js = write_model_files(Path(args.out), args.height, arms_meet=not args.actor_arms_torso_only)
    print(f"wrote {xml} and {js} for a {args.height:.2f} m body"
          + (" (the actor's arms touching the reactor's torso, head and legs only)" if args.actor_arms_torso_only else ""))


def cmd_export_text(args: argparse.Namespace) -> None:
    from .data.procedural.prompts import preset_prompts
    from .text.export import export_prompts, export_text_encoder, preset_rows

    out = Path(args.out)
    presets = preset_prompts()
    info = export_text_encoder(out, [t for styles in presets.values() for ts in styles.values() for t in ts])
    print(f"wrote {out / 'text-encoder'}: {info['bytes'] / 1e6:.1f} MB int8, "
          f"min cosine vs PyTorch {info['check']['min_cosine_int8_vs_pytorch']:.4f}, {info['export_seconds']} s")
    n = export_prompts(out / "prompts.json", preset_rows(presets))
    print(f"wrote {out / 'prompts.json'}: {n} preset prompts")


def cmd_data_import(args: argparse.Namespace) -> None:
    from .data.clip import DataError, save_clips

    try:
        if args.interhuman:
            from .data.interhuman import load_interhuman

            clips = load_interhuman(Path(args.interhuman), actor=args.actor)
        else:
            from .data.bvh import load_bvh_pair

            clips = [load_bvh_pair(Path(args.bvh[0]), Path(args.bvh[1]), scale=args.scale,
                                   texts=args.text or [], kind=args.kind)]
    except DataError as e:
        raise UserError(str(e)) from None
    if not clips:
        raise UserError(f"{args.interhuman}: no takes found")
    save_clips(Path(args.out), clips)
    print(f"wrote {args.out}: {len(clips)} clip(s), {sum(c.frames for c in clips)} frames at 30 fps")


def cmd_train(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .planner.train import TrainConfig, plot_curves, train

    try:
        cfg = TrainConfig.load(Path(args.config)) if args.config else TrainConfig()
        if args.data:
            cfg.data = args.data
        if args.out:
            cfg.out = args.out
        out = train(cfg, resume=args.resume)
    except DataError as e:
        raise UserError(str(e)) from None
    curves = Path(args.curves) if args.curves else out / "curves.png"
    plot_curves(out / "log.csv", curves)
    print(f"trained {cfg.total_iters} iterations into {out}; curves {curves}")


def cmd_export(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .planner.export import export

    try:
        onnx_path, json_path = export(Path(args.checkpoint), Path(args.out), args.steps, args.cfg_scale, args.stride)
    except (DataError, ValueError) as e:
        raise UserError(str(e)) from None
    print(f"wrote {onnx_path} and {json_path}; browser fixtures: python scripts/make-planner-fixtures.py")


def cmd_react(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .planner.react import Planner, load_actor, motion_metrics, react, write_motion

    try:
        planner = Planner(Path(args.model), seed=args.seed)
        if args.all:
            from .data.clip import load_clips

            clips = load_clips(Path(args.actor))
        else:
            clips = [load_actor(Path(args.actor), args.clip)]
        rows = []
        for i, clip in enumerate(clips):
            start = "standing" if clip.meta.get("actor_only") else args.start
            prompt = args.prompt if args.prompt is not None or not args.all else (clip.texts[0] if clip.texts else None)
            reactor = react(planner, clip, prompt, args.stride, start)
            name = Path(args.actor).stem + (f"_{i:03d}" if args.all else "") + "_reactor.json"
            write_motion(Path(args.out) / name, reactor, prompt, str(args.actor), i if args.all else args.clip)
            if start == "clip":
                rows.append({"kind": clip.kind, **motion_metrics(reactor, clip, planner.H)})
    except DataError as e:
        raise UserError(str(e)) from None
    print(f"wrote {len(clips)} reactor motion(s) to {args.out}")
    if args.all and rows:
        import numpy as np

        keys = [k for k in rows[0] if k != "kind"]
        print("mean over clips (planned vs the clip's own reactor): "
              + ", ".join(f"{k} {np.mean([r[k] for r in rows]):.3f}" for k in keys))


def cmd_calm(args: argparse.Namespace) -> None:
    import numpy as np

    from .data.clip import DataError
    from .planner.react import Planner, calm

    try:
        planner = Planner(Path(args.model))
        if args.steps is not None:
            planner.use_steps(args.steps)
        r = calm(planner, args.seconds, args.seeds, args.stride, args.distance, args.turned)
    except DataError as e:
        raise UserError(str(e)) from None
    turned = f", reactor started turned {args.turned:+g} deg" if args.turned else ""
    print(f"{args.model}: no prompt, still actor {args.distance} m away{turned}, re-planned every {args.stride or planner.stride} frames, "
          f"{planner.steps} DDIM steps, {args.seeds} seeds")
    print("   s | drift p50 | drift p90 | drift max | > 0.3 m | wrist rise p50 | wrist rise max | lowest pelvis "
          "| turn mean (deg, + left) | turn largest")
    seconds = r["drift_m"].shape[1]
    for i, (d, w, a) in enumerate(zip(r["drift_m"].T, r["wrist_m"].T, r["turn_deg"].T)):
        if (i + 1) % 5 == 0 or i + 1 == seconds:
            print(f"{i + 1:4d} | {np.median(d):9.3f} | {np.quantile(d, 0.9):9.3f} | {d.max():9.3f} | "
                  f"{int((d > 0.3).sum()):3d}/{len(d):<3d} | {np.median(w):14.3f} | {w.max():14.3f} | "
                  f"{r['pelvis_m'][:, : i + 1].min():13.3f} | {a.mean():+23.1f} | {a[np.abs(a).argmax()]:+12.1f}")


def cmd_answers(args: argparse.Namespace) -> None:
    import json

    import numpy as np

    from .data.clip import DataError, load_clips
    from .planner.react import Planner, answers

    try:
        planner = Planner(Path(args.model))
        if args.steps is not None:
            planner.use_steps(args.steps)
        presets = json.loads((Path(args.model).parent / "prompts.json").read_text())
        r = answers(planner, load_clips(Path(args.test)), presets, args.start)
    except FileNotFoundError as e:
        raise UserError(f"{e.filename}: no such file") from None
    except DataError as e:
        raise UserError(str(e)) from None
    w, h = r["wave"], r["handshake"]
    print(f"{args.model} on {args.test} (the page's preset prompts, guidance scale {planner.cfg_scale:g}, "
          f"{planner.steps} DDIM steps, reactor starting from {'the clip' if args.start == 'clip' else 'a standing pose'}):")
    if len(w):
        print(f"  wave back:     reactor wrist above its head in {int((w > 0).sum())}/{len(w)} wave clips "
              f"(highest above head: median {np.median(w):+.3f} m, worst {w.min():+.3f} m)")
    if len(h):
        print(f"  shake my hand: a reactor wrist within 0.25 m of the actor's right wrist in {int((h < 0.25).sum())}/{len(h)} "
              f"handshake clips (closest: median {np.median(h):.3f} m, worst {h.max():.3f} m)")
    lift, slide = r["walk_lift_m"], r["walk_slide_mps"]
    walked = ~np.isnan(lift)
    for col, who in ((0, "planned"), (1, "recorded")):
        if walked[:, col].any():
            print(f"  walking up ({who} reactors, {int(walked[:, col].sum())} walk): ankles rise {np.nanmedian(lift[:, col]):.3f} m "
                  f"(median; lowest {np.nanmin(lift[:, col]):.3f}), a planted ankle slides at {np.nanmedian(slide[:, col]):.2f} m/s")
    way = r["make_way_m"]
    if len(way):
        print(f"  make way (no prompt, {len(way)} clips of an actor walking at the reactor): the pelvises come within "
              f"{np.median(way[:, 0]):.2f} m planned (median; closest {way[:, 0].min():.2f}), {np.median(way[:, 1]):.2f} m recorded")


def cmd_bench_planner(args: argparse.Namespace) -> None:
    from .planner.bench import bench

    bench(Path(args.model), args.config, args.iters, None if args.no_docs else Path(args.docs))


def cmd_planner_table(args: argparse.Namespace) -> None:
    from .planner.sweep import latency_table, sweep

    if args.latency_only:
        latency_table(Path(args.out))
    else:
        sweep(Path(args.data), Path(args.out), args.iters)


def cmd_data(args: argparse.Namespace) -> None:
    from .data.procedural.dataset import build_dataset

    if not 0 < args.hours <= 100:
        raise UserError(f"--hours {args.hours} must be in (0, 100]")
    if args.workers < 1:
        raise UserError(f"--workers {args.workers} must be at least 1")
    info = build_dataset(Path(args.out), args.hours, args.seed, args.workers)
    if args.preview:
        from .data.procedural.preview import render_kinds

        render_kinds(Path(args.preview), info["kinds"], seed=args.seed)
    counts = ", ".join(f"{k} {v['clips']} clips" for k, v in info["splits"].items())
    print(f"wrote {info['hours']:.2f} h of SYNTHETIC procedural motion to {args.out} ({counts}) in "
          f"{info['generation_seconds']:.0f} s = {info['minutes_per_hour_of_data']:.2f} min per hour of data")


def cmd_policy_smoke(args: argparse.Namespace) -> None:
    import json

    from .policy.bench import bench_env
    from .policy.ppo import smoke
    from .policy.spec import load_spec, spec_to_json

    xml = Path(args.models) / "humanoid.xml"
    if not xml.is_file():
        raise UserError(f"{xml}: no such file (run `humanx body` first)")
    if args.envs < 1 or args.iterations < 1:
        raise UserError("--envs and --iterations must be at least 1")
    clips = None
    if args.clips:
        from .data.clip import DataError, load_clips

        try:
            clips = load_clips(Path(args.clips))[: args.max_clips]
        except DataError as e:
            raise UserError(str(e)) from None
        if any(c.angles is None for c in clips):
            raise UserError(f"{args.clips}: clips without joint angles cannot be tracking references")
    if args.spec_out:
        Path(args.spec_out).write_text(json.dumps(spec_to_json(load_spec(xml)), indent=1) + "\n")
        print(f"wrote the policy interface to {args.spec_out}")
    b = bench_env(xml, num_envs=args.envs, steps=args.bench_steps, seed=args.seed)
    print(
        f"env: {b['control_steps_per_cpu_s']:.0f} control steps/s per CPU second ({b['substeps']} substeps each; "
        f"physics alone {b['physics_only_control_steps_per_cpu_s']:.0f}), {b['control_steps_per_wall_s']:.0f}/s wall"
    )
    r = smoke(xml, iterations=args.iterations, num_envs=args.envs, seed=args.seed, amp=not args.no_amp,
              export_dir=args.export, clips=clips)
    print(
        f"ppo: {r['iterations_per_cpu_s']:.2f} iterations/s per CPU second ({r['train_seconds']:.1f} s wall); "
        f"deterministic-policy reward {r['eval_before']:.3f} -> {r['eval_after']:.3f}"
    )
    if args.export:
        print(f"wrote {args.export}/policy.onnx and policy.json (checked against PyTorch)")


def cmd_train_policy(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .policy.train import CONFIGS, PolicyTrainConfig, plot_curves, train_policy

    try:
        cfg = PolicyTrainConfig.load(Path(args.config) if args.config else CONFIGS / "cpu.json")
        for key in ("data", "out", "iterations", "max_clips", "num_envs", "init", "seed"):
            if getattr(args, key) is not None:
                setattr(cfg, key, getattr(args, key))
        if cfg.iterations < (0 if cfg.distill else 1) or cfg.num_envs < 1:
            raise UserError("num_envs must be at least 1, iterations at least 1 (0 with a distill block: the distilled policy alone)")
        out = train_policy(cfg, resume=args.resume, progress=not args.no_progress)
    except DataError as e:
        raise UserError(str(e)) from None
    if args.curves:
        plot_curves(out / "log.csv", Path(args.curves))
    files = ("distill.csv, distilled/, " if cfg.distill else "") + ("log.csv, curves.png, " if cfg.iterations else "")
    print(f"trained {cfg.iterations} PPO iterations into {out}: {files}checkpoint.pt, "
          f"policy.onnx + policy.json (copy them to public/models/ to ship)")


def cmd_policy_rollouts(args: argparse.Namespace) -> None:
    import json

    from .data.clip import DataError, load_clips, save_clips
    from .policy.rollouts import rollout_clips

    try:
        clips = [c for c in load_clips(Path(args.data)) if c.angles is not None]
        if args.clips:
            step = max(1, len(clips) // args.clips)
            clips = clips[::step][: args.clips]
        out, info = rollout_clips(Path(args.planner), clips, stride=args.stride, seed=args.seed)
    except DataError as e:
        raise UserError(str(e)) from None
    save_clips(Path(args.out), out)
    Path(args.out).with_suffix(".json").write_text(json.dumps({**info, "data": args.data}, indent=1) + "\n")
    print(f"wrote {args.out}: {info['clips']} planner roll-outs (angle conversion FK error {100 * info['fk_error_m']:.1f} cm)")


def cmd_export_policy(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .policy.train import export_run

    try:
        onnx_path, json_path = export_run(Path(args.run), Path(args.out))
    except DataError as e:
        raise UserError(str(e)) from None
    print(f"wrote {onnx_path} and {json_path}")


def cmd_ensemble_policy(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .policy.export import export_ensemble

    try:
        onnx_path, json_path = export_ensemble([Path(m) for m in args.members], Path(args.out))
    except DataError as e:
        raise UserError(str(e)) from None
    print(f"wrote {onnx_path} and {json_path}: the mean of {len(args.members)} policies")


def cmd_policy_leash(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .policy.export import set_leash

    try:
        path = set_leash(Path(args.policy), args.radius, args.return_speed, tuple(args.anchor))
    except DataError as e:
        raise UserError(str(e)) from None
    print(f"wrote {path}: the observed reference kept within {args.radius:g} m of the body (measured at "
          f"{' + '.join(args.anchor)}), going back at {args.return_speed:g} m/s" if args.radius
          else f"wrote {path}: no reference leash")


def cmd_policy_reach(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .policy.export import set_reach

    try:
        path = set_reach(Path(args.policy), args.radius)
    except DataError as e:
        raise UserError(str(e)) from None
    print(f"wrote {path}: an actor farther than {args.radius:g} m observed at {args.radius:g} m" if args.radius
          else f"wrote {path}: the actor observed wherever it is")


def cmd_eval_features(args: argparse.Namespace) -> None:
    import torch

    from .data.clip import DataError, load_clips
    from .eval.features import EvaluatorConfig, save_evaluator, train_evaluator
    from .eval.metrics import EvalError

    torch.set_num_threads(1)  # cheap by design: one core, a few minutes
    data = Path(args.data)
    try:
        train, val = load_clips(data / "train.npz"), load_clips(data / "val.npz")
        model, info = train_evaluator(train, EvaluatorConfig(steps=args.steps, seed=args.seed), val=val)
    except (DataError, EvalError) as e:
        raise UserError(str(e)) from None
    info.update(data=str(data), command=f"humanx eval-features --data {args.data} --steps {args.steps} --seed {args.seed}")
    save_evaluator(model, info, Path(args.out))
    print(f"wrote {args.out}: {info['train_seconds']} s, val kind retrieval top-1 {info['val']['top1']:.3f} "
          f"(chance {info['val']['chance']:.3f}, {info['val']['windows']} windows)")


def _eval_command(args: argparse.Namespace) -> str:
    """The command line that reproduces this evaluation (for the docs)."""
    model = Path(args.model).resolve()
    model = model.relative_to(REPO_ROOT) if model.is_relative_to(REPO_ROOT) else model
    cmd = f"humanx eval --test {args.test} --data {args.data} --clips {args.clips} --iv-every {args.iv_every} --seed {args.seed}"
    cmd += " --no-planner" if args.no_planner else f" --model {model}"
    return cmd + (" --generated " + " ".join(args.generated) if args.generated else "")


def cmd_eval(args: argparse.Namespace) -> None:
    import torch

    from .data.clip import DataError
    from .eval.metrics import EvalError
    from .eval.plots import metric_bars
    from .eval.suite import COLUMNS, Budget, describe, evaluate, update_doc

    torch.set_num_threads(1)
    model = None if args.no_planner else Path(args.model)
    if model is not None and not model.is_file():
        raise UserError(f"{model}: no planner (export one with `humanx export`, or pass --no-planner)")
    budget = Budget(clips=args.clips, iv_every=args.iv_every, seed=args.seed, policy=args.policy)
    out = Path(args.out)
    try:
        res = evaluate(Path(args.test), Path(args.data), model, out / "eval.json", out / "eval.md", budget,
                       [Path(g) for g in args.generated or []], Path(args.evaluator) if args.evaluator else None)
    except (DataError, EvalError) as e:
        raise UserError(str(e)) from None
    metric_bars(res["rows"], COLUMNS, out / "metrics.png",
                f"{res['meta']['test_clips']} test clips of the SYNTHETIC procedural set; reference: val split")
    table = (out / "eval.md").read_text()
    if args.doc and update_doc(Path(args.doc), "eval", describe(res["meta"], _eval_command(args)) + table):
        print(f"updated the table in {args.doc}")
    print(table, end="")
    print(f"wrote {out / 'eval.json'}, {out / 'eval.md'}, {out / 'metrics.png'} in {res['meta']['seconds']:.0f} s")


def cmd_eval_ablations(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .eval.ablations import run_ablations
    from .eval.metrics import EvalError
    from .eval.suite import Budget, update_doc

    if args.iters < 1:
        raise UserError("--iters must be at least 1")
    out = Path(args.out)
    try:
        run_ablations(Path(args.data), out, args.iters, Budget(clips=args.clips, iv_every=args.iv_every, seed=args.seed))
    except (DataError, EvalError) as e:
        raise UserError(str(e)) from None
    table = (out / "ablations.md").read_text()
    cmd = f"humanx eval-ablations --data {args.data} --iters {args.iters} --clips {args.clips} --iv-every {args.iv_every} --seed {args.seed}"
    if args.doc and update_doc(Path(args.doc), "ablations", f"Produced by `{cmd}`.\n\n" + table):
        print(f"updated the ablation table in {args.doc}")
    print(table, end="")
    print(f"wrote {out / 'ablations.json'}, {out / 'ablations.md'}, {out / 'ablations.png'}")


def _rel(path) -> str:
    """A path as the docs print it: relative to the repository where it lies inside it."""
    p = Path(path).resolve()
    return str(p.relative_to(REPO_ROOT)) if p.is_relative_to(REPO_ROOT) else str(path)


def cmd_eval_policy(args: argparse.Namespace) -> None:
    from .data.clip import DataError
    from .eval.metrics import EvalError
    from .eval.suite import update_doc
    from .policy.evaluate import LOOKAHEAD, OURS, PD, PHC, TEACHER, PolicyBudget, PolicyError, describe, evaluate_policies, markdown_table

    if args.clips < 0 or args.iv_every < 1 or args.envs < 1 or args.assist < 0:
        raise UserError("--clips must be >= 0, --iv-every and --envs >= 1, --assist >= 0")
    xml = Path(args.models) / "humanoid.xml"
    if not xml.is_file():
        raise UserError(f"{xml}: no such file (run `humanx body` first)")
    methods = {}
    if not args.no_pd:
        methods[PD] = None
    if not args.no_phc:
        methods[PHC] = Path(args.phc)
    if not args.no_policy:
        methods[OURS] = Path(args.policy)
    if args.teacher:
        methods[TEACHER] = None
    if args.lookahead:
        methods[LOOKAHEAD] = None
    if not methods:
        raise UserError("every row is switched off (--no-pd, --no-phc, --no-policy)")
    budget = PolicyBudget(clips=args.clips, assist=args.assist, iv_every=args.iv_every, envs=args.envs, seed=args.seed)
    # The JSON backs the docs' table: a comparison run that leaves the table alone (--doc '') leaves it alone too.
    out = Path(args.out) if args.out else (POLICY_EVAL_JSON if args.doc else None)
    try:
        res = evaluate_policies(Path(args.test), xml, methods, budget, out)
    except (DataError, EvalError, PolicyError) as e:
        raise UserError(str(e)) from None
    cmd = (f"humanx eval-policy --test {_rel(args.test)} --clips {args.clips} --assist {args.assist:g} "
           f"--iv-every {args.iv_every} --seed {args.seed}")
    cmd += " --no-pd" if args.no_pd else ""
    cmd += " --no-phc" if args.no_phc else f" --phc {_rel(args.phc)}"
    cmd += " --no-policy" if args.no_policy else f" --policy {_rel(args.policy)}"
    cmd += " --teacher" if args.teacher else ""
    cmd += " --lookahead" if args.lookahead else ""
    table = markdown_table(res["rows"])
    if args.doc and update_doc(Path(args.doc), "policy-eval", describe(res, cmd) + table):
        print(f"updated the table in {args.doc}")
    print(table, end="")
    print(f"wrote {out} in {res['meta']['seconds']:.0f} s" if out else f"done in {res['meta']['seconds']:.0f} s")


def cmd_eval_recovery(args: argparse.Namespace) -> None:
    from .data.clip import DataError, load_clips
    from .policy.evaluate import LOOKAHEAD, TEACHER, PolicyError, controller
    from .policy.recovery import RecoveryBudget, offset_recovery

    xml = Path(args.models) / "humanoid.xml"
    if not xml.is_file():
        raise UserError(f"{xml}: no such file (run `humanx body` first)")
    if not args.radii or min(args.radii) < 0 or args.directions < 1 or args.seconds <= 0 or args.windows < 1 or args.push < 0:
        raise UserError("--radii and --push must be >= 0, --directions and --windows >= 1, --seconds > 0")
    budget = RecoveryBudget(radii=tuple(args.radii), directions=args.directions, seconds=args.seconds,
                            windows=args.windows, push=args.push)
    who = {} if args.no_policy else {f"policy {_rel(args.policy)}": Path(args.policy)}
    who |= {TEACHER: None} if args.teacher else {}
    who |= {LOOKAHEAD: None} if args.lookahead else {}
    if not who:
        raise UserError("nothing to run (--no-policy without --teacher or --lookahead)")
    try:
        clips = load_clips(Path(args.test))
        print("controller | off by (m) | recovered | fell | median end distance (m)")
        for name, path in who.items():
            spec, make_act = controller(name, path, xml)
            res = offset_recovery(spec, clips, make_act, budget, log=lambda m: None)
            for r in res["rows"]:
                print(f"{name} | {r['radius_m']:g} | {r['recovered']:.0%} | {r['fell']:.0%} | {r['median_final_m']:.2f}")
    except (DataError, PolicyError, ValueError) as e:
        raise UserError(str(e)) from None
    pushed = f", the body sliding at {args.push:g} m/s in each" if args.push else ""
    print(f"({res['windows']} still windows of {args.seconds:g} s from {_rel(args.test)}, {args.directions} directions each{pushed})")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="humanx", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("body", help="generate humanoid.xml + skeleton.json for a body height")
    b.add_argument("--height", type=float, default=1.70)
    b.add_argument("--out", default=str(MODELS_DIR))
    b.add_argument("--actor-arms-torso-only", action="store_true",
                   help="a physics variant: the actor's arms and the reactor's pass through each other")
    b.set_defaults(func=cmd_body)
    ps = sub.add_parser("policy-smoke", help="tracking policy: env benchmark + a short PPO run (standing with root assist)")
    ps.add_argument("--models", default=str(MODELS_DIR), help="folder with humanoid.xml and skeleton.json")
    ps.add_argument("--envs", type=int, default=16)
    ps.add_argument("--iterations", type=int, default=40)
    ps.add_argument("--seed", type=int, default=0)
    ps.add_argument("--bench-steps", type=int, default=100)
    ps.add_argument("--no-amp", action="store_true", help="train without the AMP discriminator")
    ps.add_argument("--spec-out", help="also write the policy interface (policy.json without the training record) here")
    ps.add_argument("--export", help="write the smoke policy as policy.onnx + policy.json into this folder")
    ps.add_argument("--clips", help="clip archive (.npz, with angles) to track instead of the synthetic stand")
    ps.add_argument("--max-clips", type=int, default=32, help="use the first N clips of --clips")
    ps.set_defaults(func=cmd_policy_smoke)
    tp = sub.add_parser("train-policy", help="train the actor-aware tracking policy (PPO + AMP, assist curriculum) "
                        "and export policy.onnx + policy.json")
    tp.add_argument("--config", help="training config JSON (default training/humanx/policy/configs/cpu.json; gpu.json "
                    "for a GPU machine)")
    tp.add_argument("--data", help="clip archive with joint angles (overrides the config)")
    tp.add_argument("--out", help="run folder: checkpoint.pt, log.csv, curves.png, policy.onnx/json (overrides)")
    tp.add_argument("--init", help="start the actor from this checkpoint.pt or exported policy.onnx (policy.onnx#k: "
                    "member k of an ensemble; overrides the config's init)")
    tp.add_argument("--iterations", type=int, help="total PPO iterations (overrides; with --resume: run on to this)")
    tp.add_argument("--max-clips", type=int, help="use the first N clips (overrides; 0 = all)")
    tp.add_argument("--num-envs", type=int, help="parallel environments (overrides)")
    tp.add_argument("--seed", type=int, help="random seed (overrides): another member of an ensemble from the same recipe")
    tp.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt (or mid-distillation, OUT/distill-state.pt)")
    tp.add_argument("--curves", help="also write the curves PNG here (e.g. under docs/)")
    tp.add_argument("--no-progress", action="store_true", help="no progress bar")
    tp.set_defaults(func=cmd_train_policy)
    pr = sub.add_parser("policy-rollouts", help="planner roll-outs over data-set clips, as tracking references for the policy")
    pr.add_argument("--planner", default=str(MODELS_DIR / "planner.onnx"))
    pr.add_argument("--data", default="data/procedural/train.npz")
    pr.add_argument("--out", default="data/rollouts/train.npz")
    pr.add_argument("--clips", type=int, default=400, help="clips, evenly spread (0 = all)")
    pr.add_argument("--stride", type=int, help="re-plan every S frames (default: the sidecar's, the page's)")
    pr.add_argument("--seed", type=int, default=0)
    pr.set_defaults(func=cmd_policy_rollouts)
    ep = sub.add_parser("export-policy", help="export a policy run's checkpoint (finished or not) to policy.onnx + policy.json")
    ep.add_argument("--run", default="runs/policy/cpu", help="run folder with checkpoint.pt and config.json")
    ep.add_argument("--out", default=str(MODELS_DIR), help="where to write policy.onnx + policy.json")
    ep.set_defaults(func=cmd_export_policy)
    en = sub.add_parser("ensemble-policy", help="one policy.onnx + policy.json that averages several exported policies' actions")
    en.add_argument("members", nargs="+", help="policy.onnx files, each with its policy.json beside it (policy.onnx#k: member k of an ensemble)")
    en.add_argument("--out", default=str(MODELS_DIR), help="where to write policy.onnx + policy.json")
    en.set_defaults(func=cmd_ensemble_policy)
    le = sub.add_parser("policy-leash", help="set how far the observed reference may stay from the body "
                        "(policy.json's observation.ref_leash; read by the page and the evaluation)")
    le.add_argument("policy", nargs="?", default=str(MODELS_DIR / "policy.onnx"), help="an exported policy.onnx (its policy.json is rewritten)")
    le.add_argument("--radius", type=float, required=True, help="m; 0: off")
    le.add_argument("--return-speed", type=float, default=0.0, help="m/s at which the shift goes back to 0")
    le.add_argument("--anchor", nargs="+", default=["pelvis"], metavar="JOINT",
                    help="the joints whose mean over the floor the leash measures, body against reference "
                         "(left_ankle right_ankle: a lean over planted feet does not move the reference)")
    le.set_defaults(func=cmd_policy_leash)
    ar = sub.add_parser("policy-reach", help="set how far off the policy may observe the actor "
                        "(policy.json's observation.actor_reach; read by the page and the evaluation)")
    ar.add_argument("policy", nargs="?", default=str(MODELS_DIR / "policy.onnx"), help="an exported policy.onnx (its policy.json is rewritten)")
    ar.add_argument("--radius", type=float, required=True, help="m; 0: off")
    ar.set_defaults(func=cmd_policy_reach)
    t = sub.add_parser("export-text", help="export the int8 ONNX text encoder + tokenizer and prompts.json")
    t.add_argument("--out", default=str(MODELS_DIR))
    t.set_defaults(func=cmd_export_text)
    d = sub.add_parser("data-import", help="convert InterHuman takes or a paired-BVH take into a clip archive")
    src = d.add_mutually_exclusive_group(required=True)
    src.add_argument("--interhuman", metavar="ROOT", help="InterHuman root (motions_processed/, annots/)")
    src.add_argument("--bvh", nargs=2, metavar=("ACTOR.bvh", "REACTOR.bvh"), help="one BVH file per person")
    d.add_argument("--out", required=True, help="clip archive (.npz) to write")
    d.add_argument("--actor", choices=["person1", "person2"], default="person1", help="InterHuman: who acts")
    d.add_argument("--scale", type=float, help="BVH: metres per file unit (default: recognised from body size)")
    d.add_argument("--text", action="append", help="BVH: a description of the reaction (repeatable)")
    d.add_argument("--kind", default="unknown", help="BVH: interaction kind label")
    d.set_defaults(func=cmd_data_import)
    g = sub.add_parser("data", help="generate the procedural (synthetic) two-person interaction data set")
    g.add_argument("--out", default="data/procedural", help="folder for train/val/test.npz + info.json")
    g.add_argument("--hours", type=float, default=2.0, help="hours of 30 fps motion to generate (0.02 for CI)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--workers", type=int, default=2, help="generator processes")
    g.add_argument("--preview", metavar="PNG", help="also draw stick figures of every kind into this image")
    g.set_defaults(func=cmd_data)
    _add_planner_parsers(sub)
    _add_eval_parsers(sub)
    return p


def _add_eval_parsers(sub) -> None:
    """The evaluation suite (supplementary C.2): evaluator training, the metric table, the ablations."""
    from .eval.features import CHECKPOINT

    f = sub.add_parser("eval-features", help="train the contrastive motion/text evaluator behind FID, Diversity, MMDist")
    f.add_argument("--data", default="data/procedural", help="folder with train.npz and val.npz")
    f.add_argument("--out", default=str(CHECKPOINT))
    f.add_argument("--steps", type=int, default=3000)
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(func=cmd_eval_features)
    e = sub.add_parser("eval", help="the metric table: ground truth, baselines, planner; JSON + Markdown + bars")
    e.add_argument("--test", default="data/procedural/test.npz", help="test clip archive")
    e.add_argument("--data", default="data/procedural", help="folder with train.npz (retrieval) and val.npz (reference)")
    e.add_argument("--model", default=str(MODELS_DIR / "planner.onnx"))
    e.add_argument("--no-planner", action="store_true", help="leave the planner rows out")
    e.add_argument("--policy", default=str(MODELS_DIR / "policy.onnx"),
                   help="tracking policy for the physics rows (planner output tracked in MuJoCo; '' = leave them out)")
    e.add_argument("--generated", nargs="+", metavar="JSON",
                   help="also score these motions: `humanx react` output or two-person clip JSON (e.g. from the page)")
    e.add_argument("--clips", type=int, default=0, help="test clips, evenly spread (default 0: the whole split)")
    e.add_argument("--iv-every", type=int, default=5, help="interpenetration volume on every k-th frame")
    e.add_argument("--evaluator", help=f"feature-extractor checkpoint (default {CHECKPOINT.name} in humanx/eval)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", default="docs/results", help="folder for eval.json, eval.md, metrics.png")
    e.add_argument("--doc", default="docs/results.md", help="also put the table between this file's "
                   "<!-- eval:start/end --> markers ('' = don't)")
    e.set_defaults(func=cmd_eval)
    a = sub.add_parser("eval-ablations", help="Tab. 7-style ablations: short training runs, scored as `humanx eval`")
    a.add_argument("--data", default="data/procedural", help="folder with train/val/test.npz")
    a.add_argument("--iters", type=int, default=300, help="supervised training iterations per variant")
    a.add_argument("--clips", type=int, default=26, help="test clips, evenly spread (0 = the whole split)")
    a.add_argument("--iv-every", type=int, default=5, help="interpenetration volume on every k-th frame")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--out", default="docs/results/ablations", help="folder for ablations.json/.md/.png")
    a.add_argument("--doc", default="docs/results.md", help="also put the table between this file's "
                   "<!-- ablations:start/end --> markers ('' = don't)")
    a.set_defaults(func=cmd_eval_ablations)
    ep = sub.add_parser("eval-policy", help="Tab. 8: the tracking policy on the test reactions (PD + assist, PHC, ours): "
                       "IV, success, E_mpjpe / E_acc / E_vel -> JSON + the docs table")
    ep.add_argument("--test", default="data/procedural/test.npz", help="test clip archive (with joint angles)")
    ep.add_argument("--models", default=str(MODELS_DIR), help="folder with humanoid.xml and skeleton.json")
    ep.add_argument("--clips", type=int, default=0, help="the first N test clips (default 0: all)")
    ep.add_argument("--assist", type=float, default=1.0, help="root assist of the PD row (the page's default 1.0)")
    ep.add_argument("--policy", default=str(MODELS_DIR / "policy.onnx"), help="the actor-aware policy (row 'Ours')")
    ep.add_argument("--phc", default="runs/policy/cpu-phc/policy.onnx",
                   help="a policy trained without the actor-aware terms (configs/cpu-phc.json; row 'PHC')")
    ep.add_argument("--no-pd", action="store_true", help="leave the PD + assist row out")
    ep.add_argument("--no-phc", action="store_true", help="leave the PHC row out")
    ep.add_argument("--no-policy", action="store_true", help="leave the 'Ours' row out")
    ep.add_argument("--teacher", action="store_true", help="add the balance teacher the policy is distilled from "
                   "(privileged state, no assist): the ceiling of distillation")
    ep.add_argument("--lookahead", action="store_true", help="add the look-ahead teacher (the balance teacher steered "
                   "by short roll-outs of itself; policy/lookahead.py): about 34x slower than --teacher")
    ep.add_argument("--iv-every", type=int, default=5, help="interpenetration volume on every k-th frame")
    ep.add_argument("--envs", type=int, default=16, help="clips simulated side by side")
    ep.add_argument("--seed", type=int, default=0, help="seed of IV's Monte Carlo points")
    ep.add_argument("--out", help=f"JSON: per-method aggregates + per-clip rows (default {POLICY_EVAL_JSON}, "
                    "not written with --doc '' unless given)")
    ep.add_argument("--doc", default="docs/results.md", help="also put the table between this file's "
                   "<!-- policy-eval:start/end --> markers ('' = don't)")
    ep.set_defaults(func=cmd_eval_policy)
    er = sub.add_parser("eval-recovery", help="the policy started off a still reference (0.1-0.3 m): does it step "
                        "back or walk off? (policy/recovery.py)")
    er.add_argument("--test", default="data/procedural/test.npz", help="clip archive (with joint angles)")
    er.add_argument("--models", default=str(MODELS_DIR), help="folder with humanoid.xml and skeleton.json")
    er.add_argument("--policy", default=str(MODELS_DIR / "policy.onnx"))
    er.add_argument("--no-policy", action="store_true", help="only the teachers")
    er.add_argument("--teacher", action="store_true", help="also the balance teacher")
    er.add_argument("--lookahead", action="store_true", help="also the look-ahead teacher (~34x slower)")
    er.add_argument("--radii", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3], help="metres off the reference (0: started on it, the windows' own difficulty)")
    er.add_argument("--directions", type=int, default=4, help="directions per radius, around the reference's heading")
    er.add_argument("--seconds", type=float, default=3.0, help="how long each window stands and each run lasts")
    er.add_argument("--windows", type=int, default=24, help="still windows, at most one per clip")
    er.add_argument("--push", type=float, default=0.0, help="m/s: each run's body also starts sliding over the floor at this "
                    "speed, in its direction (as after a shove; with --radii 0: started on the reference)")
    er.set_defaults(func=cmd_eval_recovery)


def _add_planner_parsers(sub) -> None:
    """The reaction diffusion planner's subcommands: train, export, react, bench-planner, planner-table."""
    t = sub.add_parser("train", help="scheduled training of the reaction diffusion planner (Alg. 2)")
    t.add_argument("--config", help="training config JSON (training/humanx/planner/configs/)")
    t.add_argument("--data", help="clip .npz or folder of them (overrides the config)")
    t.add_argument("--out", help="run folder: checkpoint, log.csv, config.json (overrides the config)")
    t.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    t.add_argument("--curves", help="where to write the curves PNG (default OUT/curves.png)")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("export", help="export a planner checkpoint to planner.onnx + planner.json")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--out", default=str(MODELS_DIR))
    e.add_argument("--steps", type=int, help="DDIM steps the browser runs (default: the training config's)")
    e.add_argument("--cfg-scale", type=float, help="classifier-free guidance scale of prompted plans (default: the training config's)")
    e.add_argument("--stride", type=int, help="frames between the page's re-plans, the sidecar's stride_default "
                   "(default: PAGE_STRIDE of planner/export.py; the training stride is the config's)")
    e.set_defaults(func=cmd_export)
    r = sub.add_parser("react", help="offline reaction: plan a reactor for an actor motion")
    r.add_argument("--actor", required=True, help="clip .npz (person 0 is the actor) or motion JSON")
    r.add_argument("--out", required=True, help="folder for <actor>_reactor.json")
    r.add_argument("--prompt", help="text prompt (default: unconditioned)")
    r.add_argument("--model", default=str(MODELS_DIR / "planner.onnx"))
    r.add_argument("--clip", type=int, default=0, help="which clip of a .npz archive")
    r.add_argument("--stride", type=int, help="re-plan every S frames (default: the sidecar's, the page's)")
    r.add_argument("--start", choices=["clip", "standing"], default="clip",
                   help="reactor's first H frames: the clip's person 1, or a standing body facing the actor")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--all", action="store_true",
                   help="every clip of the .npz (each with its own first prompt) and print metrics vs its reactor")
    r.set_defaults(func=cmd_react)
    c = sub.add_parser("calm", help="the page's calm case offline: drift of an unprompted reactor facing a still actor")
    c.add_argument("--model", default=str(MODELS_DIR / "planner.onnx"))
    c.add_argument("--seconds", type=float, default=30.0)
    c.add_argument("--seeds", type=int, default=20)
    c.add_argument("--stride", type=int, help="re-plan every S frames (default: the sidecar's, the page's)")
    c.add_argument("--steps", type=int, help="DDIM steps (default: the sidecar's)")
    c.add_argument("--distance", type=float, default=1.5, help="metres between the two (the page's start)")
    c.add_argument("--turned", type=float, default=0.0,
                   help="start the reactor turned this many degrees to its left: does it face the actor again (turn -> -turned)?")
    c.set_defaults(func=cmd_calm)
    an = sub.add_parser("answers", help="the page's prompted quality tests offline: wave back / shake my hand on the test clips")
    an.add_argument("--model", default=str(MODELS_DIR / "planner.onnx"), help="planner.onnx (prompts.json beside it)")
    an.add_argument("--test", default="data/procedural/test.npz")
    an.add_argument("--start", choices=["clip", "standing"], default="clip",
                    help="the reactor's first H frames: the clip's, or standing still facing the actor (the page's)")
    an.add_argument("--steps", type=int, help="DDIM steps (default: the sidecar's)")
    an.set_defaults(func=cmd_answers)
    bp = sub.add_parser("bench-planner", help="planner benchmarks: generator min/h, training it/s, plan latency, file size -> docs/benchmarks.md")
    bp.add_argument("--model", default=str(MODELS_DIR / "planner.onnx"))
    bp.add_argument("--config", help="training config JSON whose it/s to measure (default: shipped)")
    bp.add_argument("--iters", type=int, default=20)
    bp.add_argument("--docs", default=str(REPO_ROOT / "docs" / "benchmarks.md"),
                    help="markdown file whose planner section is rewritten")
    bp.add_argument("--no-docs", action="store_true", help="only print")
    bp.set_defaults(func=cmd_bench_planner)
    pt = sub.add_parser("planner-table", help="quality-vs-latency sweep (short runs) -> markdown table")
    pt.add_argument("--data", default="data/procedural")
    pt.add_argument("--out", default="docs/planner/latency_quality.md")
    pt.add_argument("--iters", type=int, default=300, help="training iterations per row")
    pt.add_argument("--latency-only", action="store_true", help="only re-time each row's graph (no training)")
    pt.set_defaults(func=cmd_planner_table)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except UserError as e:
        print(f"humanx {args.command}: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
