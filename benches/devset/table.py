#!/usr/bin/env python3
"""The dev-set table from the files `run.sh` leaves under OUT/<model>/ (stdlib only).

    table.py OUT DATA MODEL... [--gallery DIR]

Writes OUT/table.md (also to stdout) and OUT/table.json; with --gallery, DIR/README.md listing
DIR/<model>.png. Rows sorted by model name; figures rounded so that reruns diff cleanly (the
times, of course, vary).
"""
import json
import os
import sys


def read(path, default=None):
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError:
        return default


def read_json(path):
    text = read(path)
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return None


def rc(d, name):
    t = read(os.path.join(d, name + ".rc"))
    return None if t is None else int(t.strip() or 1)


def reason(d, name, mesh=None):
    """The one-line reason from a run's stderr (the `error:` line, path prefix dropped)."""
    text = read(os.path.join(d, name + ".err"), "") or ""
    lines = [l.strip() for l in text.splitlines() if l.strip()]
    line = next((l for l in lines if l.startswith("error:")), lines[-1] if lines else "")
    line = line[len("error:"):].strip() if line.startswith("error:") else line
    # "PATH: message" -> "message" (the path is the mesh or the gt file)
    head, sep, rest = line.partition(": ")
    if sep and ("/" in head or head.endswith((".json", ".glb", ".gltf", ".obj"))):
        line = rest
    return line.replace("; --force writes the rig anyway", "")


def model_row(out, data, m):
    d = os.path.join(out, m)
    row = {"model": m, "gt": f"gt/{m}.json"}
    r = rc(d, "rig")
    row["exit_status"] = r
    if r != 0:
        row["reason"] = reason(d, "rig")
    # refused: the humanoid check said no (exit 2, "not a humanoid"); unreadable: the file did
    # not load; error: anything else
    if r == 0:
        row["status"] = "rigged"
    elif r == 2 and row["reason"].startswith("not a humanoid"):
        row["status"] = "refused"
    elif r == 2 and row["reason"].startswith("not a valid"):
        row["status"] = "unreadable"
    else:
        row["status"] = "error"
    scored = "rig" if r == 0 else "forced"
    row["figures_from"] = "rig" if r == 0 else "--force rig"
    if r != 0:
        row["forced_exit_status"] = rc(d, "forced")
        if row["forced_exit_status"] not in (0, None):
            row["forced_reason"] = reason(d, "forced")
    rep = read_json(os.path.join(d, "report.json" if r == 0 else "forced-report.json"))
    if rep:
        hum = rep.get("humanoid") or {}
        row["vertices_in"] = (rep.get("clean") or {}).get("vertices_in")
        row["vertices"] = rep.get("vertices")
        row["body_vertices"] = rep.get("body_vertices")
        row["envelope"] = rep.get("envelope") is not None
        row["confidence"] = hum.get("confidence")
        row["reasons"] = hum.get("reasons") or []
        row["time_s"] = (rep.get("timings_s") or {}).get("total")
        row["warnings"] = rep.get("warnings") or []
    ev = read_json(os.path.join(d, "eval.out")) if rc(d, "eval") == 0 else None
    if ev:
        row["eval"] = {
            k: ev.get(k)
            for k in ("predicted_joints", "reference_joints", "cd_j2j", "cd_j2b", "cd_b2b",
                      "named_mean", "named_max", "missing", "inside_fraction")
        }
        named = ev.get("named") or []
        if named:
            worst = max(named, key=lambda e: e["error"])
            row["eval"]["named_worst"] = worst["name"]
        row["eval"]["named"] = {e["name"]: e["error"] for e in named}
    elif rc(d, "eval") is not None:
        row["eval_error"] = reason(d, "eval")
    s = rc(d, "skel")
    if s is not None:
        row["skeleton_status"] = "skinned" if s == 0 else "refused"
        if s != 0:
            row["skeleton_reason"] = reason(d, "skel")
        se = read_json(os.path.join(d, "skel-eval.out")) if rc(d, "skel-eval") == 0 else None
        if se and se.get("skin"):
            k = se["skin"]
            row["skin"] = {x: k.get(x) for x in ("l1_mean", "precision", "recall", "matched_by",
                                                   "vertices", "max_abs_diff", "part_agreement")}
            d = k.get("deformation")
            if d:
                row["deformation"] = {x: d.get(x) for x in ("mean", "max", "poses",
                                                            "fit_residual_max")}
            elif k.get("deformation_absent"):
                row["deformation_absent"] = k["deformation_absent"]
        elif s == 0:
            row["skeleton_reason"] = reason(d, "skel-eval") if rc(d, "skel-eval") else \
                "eval scored no skinning"
    return row


def f4(x):
    return "–" if x is None else f"{x:.4f}"


def mean(xs):
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def short(text, n=90):
    return text if len(text) <= n else text[: n - 1].rstrip() + "…"


def cell(text):
    return text.replace("|", "\\|")


def table(rows):
    out = []
    out.append("| model | vertices | rigged / refused (reason) | confidence | CD-J2J | named mean "
               "| named max (joint) | inside | skin L1 (GT skeleton) | skin P / R | same body part "
               "| deform mean / max (GT skeleton) | time |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    notes = []
    for r in rows:
        ev = r.get("eval") or {}
        if r["status"] == "rigged":
            status = "rigged"
        else:
            rs = r.get("reasons") or []
            first = rs[0] if rs else r.get("reason", "")
            more = f" (+{len(rs) - 1} more)" if len(rs) > 1 else ""
            forced = "figures forced" if r.get("forced_exit_status") == 0 else "no figures"
            status = f"**{r['status']}**: {short(first, 70)}{more}; {forced}"
            notes.append(f"- `{r['model']}` ({r['status']}): {r.get('reason', '')}")
        conf = "–" if r.get("confidence") is None else f"{r['confidence']:.2f}"
        inside = "–" if ev.get("inside_fraction") is None else f"{100 * ev['inside_fraction']:.0f}%"
        nmax = f4(ev.get("named_max"))
        if ev.get("named_worst"):
            nmax += f" ({ev['named_worst']})"
        if r.get("eval_error"):
            notes.append(f"- `{r['model']}` eval: {r['eval_error']}")
        k = r.get("skin")
        if k:
            l1 = f"{k['l1_mean']:.3f}"
            pr = f"{k['precision']:.2f} / {k['recall']:.2f}"
            pa = "–" if k.get("part_agreement") is None else f"{100 * k['part_agreement']:.1f}%"
        else:
            pa = "–"
            l1 = "refused: " + short(r.get("skeleton_reason", "not run"), 60)
            pr = "–"
            notes.append(f"- `{r['model']}` --skeleton: {r.get('skeleton_reason', 'not run')}")
        d = r.get("deformation")
        if d:
            deform = f"{d['mean']:.4f} / {d['max']:.4f}"
        elif k and r.get("deformation_absent") == "the reference has no poses":
            deform = "no poses"
        elif k and r.get("deformation_absent"):
            deform = "–"
            notes.append(f"- `{r['model']}` deformation: {r['deformation_absent']}")
        else:
            deform = "–"
        verts = r.get("vertices_in")
        verts = "–" if verts is None else f"{verts} ({'envelope' if r.get('envelope') else 'body'} {r.get('body_vertices')})"
        t = "–" if r.get("time_s") is None else f"{r['time_s']:.2f} s"
        out.append("| " + " | ".join(cell(c) for c in (
            r["model"], verts, status, conf, f4(ev.get("cd_j2j")), f4(ev.get("named_mean")),
            nmax, inside, l1, pr, pa, deform, t)) + " |")
    rig = [r for r in rows if r["status"] == "rigged"]
    ev = lambda rs, k: mean([(r.get("eval") or {}).get(k) for r in rs])
    skin = mean([(r.get("skin") or {}).get("l1_mean") for r in rows])
    parts = [(r.get("skin") or {}).get("part_agreement") for r in rows]
    parts = [x for x in parts if x is not None]
    deformed = [r["deformation"] for r in rows if r.get("deformation")]
    summary = {
        "models": len(rows),
        "rigged": len(rig),
        "refused": sum(1 for r in rows if r["status"] == "refused"),
        "unreadable": sum(1 for r in rows if r["status"] == "unreadable"),
        "error": sum(1 for r in rows if r["status"] == "error"),
        "skinned_with_gt_skeleton": sum(1 for r in rows if r.get("skin")),
        "mean_cd_j2j_all": ev(rows, "cd_j2j"),
        "mean_named_mean_all": ev(rows, "named_mean"),
        "mean_cd_j2j_rigged": ev(rig, "cd_j2j"),
        "mean_named_mean_rigged": ev(rig, "named_mean"),
        "mean_skin_l1": skin,
        "min_part_agreement": min(parts, default=None),
        "deformation_models": len(deformed),
        "mean_deformation_mean": mean([d["mean"] for d in deformed]),
        "max_deformation_max": max((d["max"] for d in deformed), default=None),
    }
    out.append("")
    out.append(
        f"{summary['rigged']} of {summary['models']} rigged without --force "
        f"({summary['refused']} refused, {summary['unreadable']} unreadable); "
        f"vertices: in the file (body: the main body that is rigged, welded; envelope: the "
        f"closed surface around all parts the joints were found on); "
        f"--skeleton GT.json skinned {summary['skinned_with_gt_skeleton']}."
    )
    out.append(
        f"Mean over the {sum(1 for r in rows if r.get('eval'))} models with figures (refused ones from their --force rig): "
        f"CD-J2J {f4(summary['mean_cd_j2j_all'])}, named mean {f4(summary['mean_named_mean_all'])}; "
        f"over the {len(rig)} rigged: CD-J2J {f4(summary['mean_cd_j2j_rigged'])}, "
        f"named mean {f4(summary['mean_named_mean_rigged'])}; "
        f"skin L1 with the GT skeleton {'–' if skin is None else f'{skin:.3f}'} (mean over those skinned), "
        f"strongest bone on the artist's body part for at least "
        f"{'–' if not parts else f'{100 * min(parts):.1f}%'} of each model's vertices; "
        f"deformation error with the GT skeleton in the gt poses (our weights against the artist's, "
        f"of the bbox) over the {len(deformed)} with poses: mean {f4(summary['mean_deformation_mean'])}, "
        f"largest max {f4(summary['max_deformation_max'])}."
    )
    if notes:
        out.append("")
        out.append("Reasons, in full:")
        out.append("")
        out.extend(notes)
    return "\n".join(out) + "\n", summary


def gallery_readme(rows, gdir):
    lines = ["# Gallery: the dev set rigged", "",
             "Each model of `../shared/data/gt` rigged by `autorig --backend cpu rig` from its "
             "original file and drawn by `autorig preview --width 800 --height 450` (front and side "
             "views coloured by body part, the skeleton and its names). Made by "
             "`benches/devset/run.sh --gallery`; the figures are in BENCHMARKS.md (\"Dev set\"). "
             "Models the rigger refuses are shown from their `--force` rig and marked forced.", ""]
    for r in rows:
        png = f"{r['model']}.png"
        if not os.path.exists(os.path.join(gdir, png)):
            lines.append(f"- `{r['model']}`: no picture ({r['status']}: "
                         f"{short(r.get('reason', ''), 80)})")
            continue
        ev = r.get("eval") or {}
        what = "rigged" if r["status"] == "rigged" else f"{r['status']}, shown **forced** (`--force`)"
        line = f"- [`{r['model']}`]({png}): {what}, CD-J2J {f4(ev.get('cd_j2j'))}"
        wpng = f"{r['model']}-weights.png"
        if os.path.exists(os.path.join(gdir, wpng)):
            line += (f"; [its left upper leg's weights]({wpng}) on every part, read back "
                     "from the file (`autorig preview --weights left_upper_leg`)")
        skins = [(p, f"{r['model']}-skin-{p}.png") for p in ("left_upper_leg", "left_upper_arm")]
        skins = [(p, f) for p, f in skins if os.path.exists(os.path.join(gdir, f))]
        if skins:
            line += ("; with its artist skeleton (`rig --skeleton`), a character of parts: the "
                     + " and ".join(f"[{p.replace('_', ' ')}]({f})" for p, f in skins)
                     + " weights on every part")
        lines.append(line)
    with open(os.path.join(gdir, "README.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def main(argv):
    gdir = None
    if "--gallery" in argv:
        i = argv.index("--gallery")
        gdir = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    out, data, models = argv[0], argv[1], sorted(set(argv[2:]), key=str.lower)
    rows = [model_row(out, data, m) for m in models]
    md, summary = table(rows)
    with open(os.path.join(out, "table.md"), "w", encoding="utf-8") as f:
        f.write(md)
    with open(os.path.join(out, "table.json"), "w", encoding="utf-8") as f:
        json.dump({"summary": summary, "models": rows}, f, indent=1, sort_keys=True)
        f.write("\n")
    if gdir:
        gallery_readme(rows, gdir)
    sys.stdout.write(md)


if __name__ == "__main__":
    main(sys.argv[1:])
