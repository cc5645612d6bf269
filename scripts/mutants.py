"""Mutation check of the definitions' tests: each mutant is one edit of src/ that keeps shapes
and sums but changes what a layer, fusion, metric or figure is. Each is applied in a scratch
copy (the checkout is never touched) and the unit tests are run there; the tests that fail are
the ones that kill it. A mutant that nothing kills is a definition the suite cannot see.

    .venv/bin/python scripts/mutants.py [all|name,name] [TESTS...]   (default: all, tests/)
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
S = "src/mpo_lightning/"
# name: (file, the text replaced, its replacement)
MUTANTS = {
    'rwmp_mean': (
        S + 'models/zoo/layers.py',
        'return torch.amax(x, dim=-1, keepdim=True)',
        'return torch.mean(x, dim=-1, keepdim=True)'),
    'gate_constant': (
        S + 'models/zoo/fusion.py',
        'return self.gate(torch.cat([fd, fr], 1).float()).softmax(-1)',
        'return (0 * self.gate(torch.cat([fd, fr], 1).float())).softmax(-1)'),
    'gate_depth_only': (
        S + 'models/zoo/fusion.py',
        'return self.gate(torch.cat([fd, fr], 1).float()).softmax(-1)',
        'return self.gate(torch.cat([fd, fd], 1).float()).softmax(-1)'),
    'gate_weights_swapped': (
        S + 'models/zoo/fusion.py',
        'torch.log(w[:, 0:1] * pd + w[:, 1:2] * pr + 1e-12)',
        'torch.log(w[:, 1:2] * pd + w[:, 0:1] * pr + 1e-12)'),
    'hcc_wraps_rows_too': (
        S + 'models/zoo/layers.py',
        'return super().forward(torch.cat([x[..., -p:], x, x[..., :p]], dim=-1))',
        'x = torch.cat([x[..., -p:, :], x, x[..., :p, :]], dim=-2); self.padding = (0, 0); return super().forward(torch.cat([x[..., -p:], x, x[..., :p]], dim=-1))'),
    'hcc_wrong_way': (
        S + 'models/zoo/layers.py',
        'torch.cat([x[..., -p:], x, x[..., :p]], dim=-1)',
        'torch.cat([x[..., :p], x, x[..., -p:]], dim=-1)'),
    'softmax_average_of_logits': (
        S + 'models/zoo/fusion.py',
        'return torch.log((pd + pr) / 2 + 1e-12)',
        'return torch.log_softmax((pd.log() + pr.log()) / 2, -1)'),
    'late_fusion_both_streams_on_depth': (
        S + 'models/zoo/fusion.py',
        'fr = torch.flatten(self.rwmp_layer(self.reflectance(x[:, 1:2])), 1)',
        'fr = torch.flatten(self.rwmp_layer(self.reflectance(x[:, 0:1])), 1)'),
    'late_fusion_streams_swapped': (
        S + 'models/zoo/fusion.py',
        'fd = torch.flatten(self.rwmp_layer(self.depth(x[:, 0:1])), 1)\n        fr = torch.flatten(self.rwmp_layer(self.reflectance(x[:, 1:2])), 1)',
        'fd = torch.flatten(self.rwmp_layer(self.depth(x[:, 1:2])), 1)\n        fr = torch.flatten(self.rwmp_layer(self.reflectance(x[:, 0:1])), 1)'),
    'per_category_is_precision': (
        S + 'callbacks/confusion.py',
        'counts.diagonal().float() / counts.sum(1).clamp_min(1)',
        'counts.diagonal().float() / counts.sum(0).clamp_min(1)'),
    'confusion_transposed': (
        S + 'callbacks/confusion.py',
        '"confusion": counts.tolist()',
        '"confusion": counts.T.tolist()'),
    'table_sample_std': (
        S + 'paper/tables.py',
        'float(np.std(vals)) if len(vals) > 1',
        'float(np.std(vals, ddof=1)) if len(vals) > 1'),
    'rotation_rolls_rows': (
        S + 'paper/figures.py',
        'net(torch.roll(xb, s, -1))',
        'net(torch.roll(xb, s, -2))'),
    'rotation_half_angles': (
        S + 'paper/figures.py',
        'shifts = np.rint(np.arange(angles) * width / angles).astype(int)',
        'shifts = np.rint(np.arange(angles) * width / angles / 2).astype(int)'),
    'gradcam_abs_not_relu': (
        S + 'viz/gradcam.py',
        'out[stream] = (cam.clamp_min(0)[:, 0], cam[:, 0])',
        'out[stream] = (cam.abs()[:, 0], cam[:, 0])'),
    'gradcam_abs_upsampled': (
        S + 'viz/gradcam.py',
        'out[stream] = (upsample_circular(cam.clamp_min(0), x.shape[-2:])[:, 0],',
        'out[stream] = (upsample_circular(cam, x.shape[-2:])[:, 0].clamp_min(0) * 0 + upsample_circular(cam, x.shape[-2:])[:, 0].abs(),'),
    'class_average_over_all_images': (
        S + 'viz/gradcam.py',
        '        ok = pred == y\n',
        '        ok = pred == pred\n'),
    'spin_radius_height_swapped': (
        S + 'paper/baselines.py',
        'ir * bins + iz',
        'iz * bins + ir'),
    'lbp_sectors_along_rows': (
        S + 'paper/baselines.py',
        'np.array_split(codes, 4, axis=1)',
        'np.array_split(codes, 4, axis=0)'),
}


def main(names, tests):
    scratch = Path(tempfile.mkdtemp(prefix="mpo-mutants-"))
    survivors = []
    for name in names:
        path, old, new = MUTANTS[name]
        work = scratch / name
        shutil.copytree(REPO / "src", work / "src")
        shutil.copytree(REPO / "tests", work / "tests")
        shutil.copytree(REPO / "conf", work / "conf")
        shutil.copy(REPO / "pyproject.toml", work / "pyproject.toml")
        target = work / path
        text = target.read_text()
        assert text.count(old) == 1, (name, text.count(old))
        target.write_text(text.replace(old, new))
        env = {**os.environ, "PYTHONPATH": str(work / "src"), "OMP_NUM_THREADS": "1"}
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
                            "-m", "not e2e", *tests], cwd=work, env=env, capture_output=True, text=True)
        failed = sorted(set(re.findall(r"^FAILED (\S+)", r.stdout, re.M)))
        summary = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]
        print(f"## {name}: {summary}")
        for f in failed:
            print("   killed by", f.split(" - ")[0])
        if not failed:
            survivors.append(name)
        sys.stdout.flush()
        shutil.rmtree(work)
    print(f"{len(names) - len(survivors)} of {len(names)} mutants killed"
          + (f"; survivors: {', '.join(survivors)}" if survivors else ""))
    return 1 if survivors else 0
if __name__ == "__main__":
    sel = sys.argv[1].split(",") if len(sys.argv) > 1 and sys.argv[1] != "all" else list(MUTANTS)
    tests = sys.argv[2:] or ["tests"]
    sys.exit(main(sel, tests))
