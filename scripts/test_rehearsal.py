"""Integration test of the robot path over the real stacks: padgrip execute
--target nao -> TCP -> scripts/nao_bridge.py -> libqi (real qimessaging) ->
scripts/virtual_nao.py (ALMotion; arms, pads and box from padgrip sim-serve)
-> wire frames on a pseudo-terminal -> padgrip's serial pad reader.

Run with a Python that has the `qi` package, after `cargo build --release`:

    VENV/bin/python -m unittest -v scripts/test_rehearsal.py

Skips (saying why) without `qi` or without target/release/padgrip.

Tolerances of the sim vs real-path comparison (same plan, same seed), the
issue's targets: force RMSE after the grasp within 10 %, maximum slip (the
box's motion in the pads) at most 2x the simulator's, box held on both. What
differs on the real path: commands cross TCP and qi (ms of latency, jitter
from the OS scheduler), ALMotion takes a command at its 20 ms cycle and
ramps to it over the next cycle, the pads' frames arrive at the HX711s'
80 Hz stamped by the reader's clock, and the experimenter takes the table
away on the pad forces padgrip shows, not on the executor's decision.

Each plan runs three times over the real path (PADGRIP_REHEARSAL_RUNS);
every run must exit 0, hold the box and stop safely, and the targets below
are judged on the median of the runs' figures: the real path's scheduling
makes single runs scatter (exp1's force RMSE measured +1 to +2 % in most
runs, once 15 % below the simulator's).

Which targets fail the test (PADGRIP_REHEARSAL_STRICT): by default (unset)
all of them, on the medians. A single exp1 run can miss the slip target:
in 2 of 27 measured runs the alignment loop engaged late (a threshold the
CoP approaches within a fraction of a mm at the grasp; ALMotion's cycle and
the PC's latency delay the loop and move it) and the box turned 1.3-1.9 deg
in the grip during transport, 3x the simulator's slip (docs/robot-protocol.md,
"Measured"); the median of three is outside 2x only when two of the three
are (about 2 % at that rate). =0 makes the targets report-only. Exit,
holding, the safe stop and the qi call coverage always fail the test.

The slip target is one-sided: the real path may not slip more than 2x the
simulator; less than half is printed but does not fail. Since the tracking
QP weights the pads' relative modes (issue 16), exp3's slip on the
simulator (0.172 mm) comes mostly from one alignment engagement at ~4.0 s,
when the right CoP crosses the aligner's 8 mm engage threshold by a few
mm; on the real path ALMotion's cycle and the latency move that crossing
and in 5 of 18 measured runs the engagement was smaller or absent
(0.038-0.085 mm; the other 13 0.09-0.17 mm), so a median of three falls
below half the simulator's in about 20 % of CI runs (one of the two
clean-clone runs it was measured in: 0.082 mm). Less slip than the
simulator is not a fault of the path the test exists to catch.

A real-time run on a shared machine can miss a 35 ms deadline for reasons
outside the path (another process holding both cores); such a run (padgrip
stopping on a timeout or the pad watchdog, or a fault run that ended before
its fault) is repeated, at most twice, and each repetition is printed. Any
other failure, or three in a row, fails the test.
"""

import os
import shutil
import statistics
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rehearse as rh  # noqa: E402

PADGRIP = os.path.join(rh.ROOT, "target", "release", "padgrip")
# The ALMotion methods nao_bridge.py calls; each must have gone through qi.
BRIDGE_CALLS = ["setStiffnesses", "setAngles", "getAngles", "getLimits", "version"]
MCAP_MAGIC = b"\x89MCAP0\r\n"
# Repetitions of a run that missed a real-time deadline (see the docstring).
RETRIES = 2
# Real-path runs per plan whose median is compared with the simulator.
AGREEMENT_RUNS = int(os.environ.get("PADGRIP_REHEARSAL_RUNS", "3"))
# Which agreement targets fail the test: "" (default), "1" all, "0" none.
STRICT = os.environ.get("PADGRIP_REHEARSAL_STRICT", "").strip()

try:
    import qi  # noqa: F401
    HAVE_QI = True
except ImportError:
    HAVE_QI = False


def say(msg):
    sys.stderr.write("\n  %s" % msg)
    sys.stderr.flush()


def timing_failure(s):
    return s.get("exit") == 1 and any(
        "timeout" in e or "watchdog" in e for e in s.get("padgrip_error") or [])


@unittest.skipUnless(HAVE_QI, "SKIPPED: the qi package is not importable (pip install qi)")
@unittest.skipUnless(os.path.exists(PADGRIP), "SKIPPED: no target/release/padgrip")
class RealPath(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="padgrip-rehearsal-")

    @classmethod
    def tearDownClass(cls):
        if os.environ.get("KEEP_REHEARSAL_LOGS"):
            say("logs kept in %s" % cls.tmp)
        else:
            shutil.rmtree(cls.tmp, ignore_errors=True)

    def run_path(self, name, plan, misalign=0.0, fault=None, fault_at=1.0, retry=True):
        out = os.path.join(self.tmp, name)
        s = rh.rehearse(os.path.join(rh.ROOT, plan), out, sys.executable, PADGRIP,
                        seed=1, misalign_deg=misalign, fault=fault, fault_at=fault_at)
        for _ in range(RETRIES):
            missed = fault is not None and not s.get("fault_hit")
            if not ((fault is None and retry and timing_failure(s)) or missed):
                break
            say("RETRY %s: the real-time run missed a deadline (%s)%s"
                % (name, "; ".join(s["padgrip_error"]),
                   " before the fault" if missed else ""))
            s = rh.rehearse(os.path.join(rh.ROOT, plan), out, sys.executable, PADGRIP,
                            seed=1, misalign_deg=misalign, fault=fault, fault_at=fault_at)
        return s

    def assert_stopped_safely(self, s):
        self.assertTrue(s["limp"], "arms not limp after the run: %s" % s["stiffness"])
        self.assertTrue(s["final_stiffness_limp"])
        self.assertEqual(s["refused"], [], "ALMotion refused calls")
        with open(os.path.join(s["logs"], "run.mcap"), "rb") as f:
            data = f.read()
        self.assertTrue(data.startswith(MCAP_MAGIC) and data.endswith(MCAP_MAGIC),
                        "the MCAP run log is not a closed MCAP file")
        return data

    def one_run(self, name, plan, misalign):
        """One real-path run, checked (exit, safe stop, qi coverage, held);
        returns its sim-vs-real table and the summary."""
        s = self.run_path(name, plan, misalign)
        sim_rc, sim = rh.sim_outcome(os.path.join(rh.ROOT, plan), PADGRIP, 1, misalign,
                                     s["logs"])
        t = rh.table(s, sim_rc, sim)
        b = s["bridge"] or {}
        say("%s sim vs real: force RMSE %.4f / %.4f N, slip %.3f / %.3f mm, %.2f / %.2f deg, "
            "held %s / %s" % (name, t["force_rmse_N"][0], t["force_rmse_N"][1] or -1,
                              t["slip_mm"][0], t["slip_mm"][1] or -1, t["slip_deg"][0],
                              t["slip_deg"][1] or -1, t["held"][0], t["held"][1]))
        self.assertTrue(b, "the bridge wrote no latencies (%s)" % s["padgrip_error"])
        say("%s bridge per tick over qi: median %.2f ms, p99 %.2f ms, %d of %d over the "
            "period, %d late state requests" % (name, b["tick_ms"]["median"],
                                                b["tick_ms"]["p99"], b["tick_over_period"],
                                                b["ticks"], b["late_ticks"]))
        self.assertEqual(s["exit"], 0, s["padgrip_error"])
        self.assert_stopped_safely(s)
        for m in BRIDGE_CALLS:
            self.assertGreater(s["calls"].get(m, 0), 0, "%s never went through qi" % m)
        self.assertEqual(s["clamped_angles"], 0)
        self.assertEqual(t["held"], [True, True])
        return t, s

    def compare(self, name, plan, misalign):
        # The real path is not deterministic (OS scheduling, qi latency,
        # ALMotion's cycle): each of AGREEMENT_RUNS runs must pass the checks
        # above, and the agreement targets are judged on the median of the
        # runs' figures against the (deterministic) simulator's.
        runs = [self.one_run("%s_%d" % (name, i + 1), plan, misalign)
                for i in range(AGREEMENT_RUNS)]
        tables = [t for t, _ in runs]
        sim_f = tables[0]["force_rmse_N"][0]
        real_f = statistics.median(t["force_rmse_N"][1] for t in tables)
        sim_s = tables[0]["slip_mm"][0]
        real_s = statistics.median(t["slip_mm"][1] for t in tables)
        say("%s median of %d real-path runs: force RMSE %.4f N (sim %.4f, %+.1f %%), "
            "slip %.3f mm (sim %.3f, x%.2f)" % (name, len(tables), real_f, sim_f,
                                                 100.0 * (real_f / sim_f - 1.0), real_s, sim_s,
                                                 real_s / sim_s))
        # The agreement targets: see the module docstring for which fail the
        # test; every miss is printed.
        misses = []
        if abs(real_f / sim_f - 1.0) > 0.10:
            misses.append((STRICT != "0", "median force RMSE %.4f N vs sim %.4f N (target "
                           "within 10 %%)"
                           % (real_f, sim_f)))
        if real_s > 2.0 * sim_s:
            misses.append((STRICT != "0",
                           "median slip %.3f mm vs sim %.3f mm (target: at most 2x)"
                           % (real_s, sim_s)))
        elif sim_s > 2.0 * real_s:
            # Less slip than the simulator: reported, never enforced (see the
            # module docstring).
            misses.append((False, "median slip %.3f mm vs sim %.3f mm (less than half)"
                           % (real_s, sim_s)))
        for enforced, m in misses:
            say("%s TARGET MISSED%s: %s" % (name, "" if enforced else " (report only)", m))
        self.assertEqual([m for enforced, m in misses if enforced], [])

    def test_exp1_matches_the_simulator(self):
        self.compare("exp1", "plans/exp1_horizontal.plan.json", 0.0)

    def test_exp3_matches_the_simulator(self):
        self.compare("exp3", "plans/exp3_lift_vertical.plan.json", 10.0)

    def test_naoqi_session_closed_mid_run(self):
        s = self.run_path("fault_session", "plans/exp1_horizontal.plan.json",
                          fault="session", fault_at=0.6)
        # padgrip sees either the bridge's `naoqi` error or, when the bridge
        # is still inside the ALMotion call the closed socket broke, silence.
        self.assertTrue(s["fault_hit"], "the run ended before the fault")
        self.assertEqual(s["exit"], 1)
        self.assertTrue(any("naoqi" in e or "timeout" in e for e in s["padgrip_error"]),
                        s["padgrip_error"])
        self.assert_stopped_safely(s)
        with open(os.path.join(s["logs"], "bridge.log")) as f:
            self.assertIn("release: reconnected to NAOqi", f.read())

    def test_pads_port_closed_mid_run(self):
        s = self.run_path("fault_pads", "plans/exp1_horizontal.plan.json",
                          fault="pads", fault_at=0.6)
        self.assertTrue(s["fault_hit"], "the run ended before the fault")
        self.assertEqual(s["exit"], 1)
        self.assertTrue(any("pad" in e for e in s["padgrip_error"]), s["padgrip_error"])
        self.assert_stopped_safely(s)

    def test_bridge_killed_mid_run(self):
        s = self.run_path("fault_bridge", "plans/exp1_horizontal.plan.json",
                          fault="bridge", fault_at=0.6)
        self.assertTrue(s["fault_hit"], "the run ended before the fault")
        self.assertEqual(s["exit"], 1)
        self.assertTrue(any("connection" in e or "bridge" in e for e in s["padgrip_error"]),
                        s["padgrip_error"])
        self.assert_stopped_safely(s)
        with open(os.path.join(s["logs"], "bridge.log")) as f:
            self.assertIn("guardian: stiffness off", f.read())


if __name__ == "__main__":
    unittest.main()
