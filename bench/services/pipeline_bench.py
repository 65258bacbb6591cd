#!/usr/bin/env python3
"""The daemons of one station fed emulated passes over loopback TCP, measured.

Used by bench/run_load_bench.sh (`load`: one pass per rate, 10x, 20x, 40x ... of the link rate
until a pass is lost or not kept up with) and bench/run_soak_bench.sh (`soak`: N passes back to
back at one rate, the long-running daemons kept up across them). Per pass it starts the daemons as
systemd would (deploy/systemd: aosat-archiverd, -reconstructd and -checkd run one pass each and
exit, aosat-ingestd is stopped with SIGTERM once the pass is archived), with per-pass names as a
pass scheduler would give them (docs/deploy.md), on the loopback Cyclone configuration.

Why Python and not `aosat emulate --tcp --rate-x`: the pass is emulated once to a file and served
here at K x the link rate by a paced sender, so the emulator's own CPU (it renders the images) is
not charged to the station; os.wait4 gives each daemon's exact CPU time and peak RSS.

A pass is *kept up with* when the sender reached >= 97 % of the asked rate (a station that falls
behind pushes back through TCP and the sender slows) and the pass is *lossless* when the raw
archive holds every byte sent, the product every sample and image of `aosat ingest` of the same
bytes (the reference), and the archiver's missing report names no packet and no image.
"""
import argparse
import json
import os
import resource
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import tomllib

CADU_BYTES = 1279  # ICD 1: ASM + 1275-byte transfer frame + RS parity, as the emulator writes them


def log(msg):
    print(f"pipeline_bench: {msg}", file=sys.stderr, flush=True)


class PacedSender(threading.Thread):
    """Serves FILE to the first client on 127.0.0.1 at bytes_per_s (16-CADU chunks, as aosat
    emulate --rate-x paces them)."""

    def __init__(self, path, bytes_per_s):
        super().__init__(daemon=True)
        self.data = open(path, "rb").read()
        self.bytes_per_s = bytes_per_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.sent = 0
        self.blocked_s = 0.0
        self.t_start = self.t_end = None
        self.error = None

    def run(self):
        try:
            conn, _ = self.sock.accept()
            chunk = 16 * CADU_BYTES
            self.t_start = time.monotonic()
            while self.sent < len(self.data):
                due = self.t_start + self.sent / self.bytes_per_s
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                part = self.data[self.sent:self.sent + chunk]
                t = time.monotonic()
                conn.sendall(part)
                self.blocked_s += time.monotonic() - t  # a full socket buffer: the station pushes back
                self.sent += len(part)
            self.t_end = time.monotonic()
            conn.shutdown(socket.SHUT_WR)
            conn.close()
        except OSError as e:
            self.error = str(e)
            self.t_end = time.monotonic()
        finally:
            self.sock.close()


class Daemon:
    def __init__(self, name, argv, log_path, nice):
        self.name = name
        self.log_path = log_path
        self.log = open(log_path, "wb")
        self.t0 = time.monotonic()
        pre = (lambda: os.nice(nice)) if nice else None
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=self.log, preexec_fn=pre)
        self.pid = self.proc.pid
        self.rc = None
        self.cpu_s = None
        self.maxrss_kb = 0
        self.t_exit = None

    def sample_peak_rss(self):
        # The peak RSS is the daemon's own VmHWM, sampled: wait4's ru_maxrss would not do, Linux
        # carries the forking parent's high-water mark (this harness's) across exec into it.
        try:
            with open(f"/proc/{self.pid}/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        self.maxrss_kb = max(self.maxrss_kb, int(line.split()[1]))
        except OSError:
            pass

    def poll(self):
        if self.rc is not None:
            return True
        self.sample_peak_rss()
        pid, status, ru = os.wait4(self.pid, os.WNOHANG)
        if pid == 0:
            return False
        self._reaped(status, ru)
        return True

    def _reaped(self, status, ru):
        self.rc = os.waitstatus_to_exitcode(status)
        self.cpu_s = ru.ru_utime + ru.ru_stime
        self.t_exit = time.monotonic()
        self.proc.returncode = self.rc  # reaped here: Popen must not wait for it again
        self.log.close()

    def wait(self, timeout_s, others=()):
        until = time.monotonic() + timeout_s
        while not self.poll():
            for o in others:
                o.poll()
            if time.monotonic() > until:
                return False
            time.sleep(0.05)
        return True

    def stop(self, sig=signal.SIGTERM, timeout_s=30):
        if self.rc is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass
            if not self.wait(timeout_s):
                os.kill(self.pid, signal.SIGKILL)
                self.wait(10)

    def live_usage(self):
        """(cpu_s, rss_kb) of a running daemon from /proc (its current RSS, not its peak)."""
        with open(f"/proc/{self.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        tick = os.sysconf("SC_CLK_TCK")
        cpu = (int(fields[11]) + int(fields[12])) / tick
        rss = 0
        with open(f"/proc/{self.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    rss = int(line.split()[1])
        return cpu, rss


QOS_FILE = ""  # --qos: one QoS file for every daemon (readers and writers must agree)


def dds_section(domain, cyclone):
    qos = f'qos_file = "{QOS_FILE}"\n' if QOS_FILE else ""
    return f'[dds]\ndomain_id = {domain}\ncyclone_config = "{cyclone}"\n' + qos


def info(aosat, product):
    out = subprocess.run([aosat, "info", product, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        return None
    return json.loads(out.stdout)


class Station:
    def __init__(self, args):
        self.a = args
        self.bin = lambda d: os.path.join(args.build, "services", d, f"aosat-{d}")
        self.aosat = os.path.join(args.build, "services", "aosat", "aosat")
        # The loopback configuration with a discovery tag of this run: participants of other
        # jobs on the same domain id (tests, other benches on this machine) are ignored, never
        # archived or replayed here, and ours never reach them (Cyclone's Discovery/Tag).
        with open(args.cyclone) as f:
            xml = f.read()
        if "<Discovery>" not in xml:
            raise SystemExit(f"pipeline_bench: {args.cyclone} has no <Discovery> section to tag")
        self.cyclone = os.path.join(args.work, "cyclonedds.xml")
        with open(self.cyclone, "w") as f:
            f.write(xml.replace("<Discovery>", f"<Discovery>\n      <Tag>aosat-bench-{os.getpid()}</Tag>", 1))
        self.work = args.work
        self.persistent = {}

    # --- the long-running daemons (soak): twind and consoled stay up across passes
    def start_persistent(self):
        w, a = self.work, self.a
        if a.twin:
            with open(f"{w}/twind.toml", "w") as f:
                f.write(f'[twind]\nqueue = "{w}/twin_queue.sqlite"\nbed_library = "{a.beds}"\n'
                        f'threads = 1\nexit_when_idle = false\n' + dds_section(a.domain, self.cyclone))
            self.persistent["twind"] = Daemon("twind", [self.bin("twind"), f"{w}/twind.toml"],
                                              f"{w}/twind.log", a.nice)
        with open(f"{w}/consoled.toml", "w") as f:
            f.write(f'[console]\nport = 0\nweb_root = ""\ncatalogue = ""\n'
                    + dds_section(a.domain, self.cyclone))
        self.persistent["consoled"] = Daemon("consoled", [self.bin("consoled"), f"{w}/consoled.toml"],
                                             f"{w}/consoled.log", a.nice)

    def wait_twin_job(self, dds_pass_id):
        """A station's next pass comes an orbit later: the running twind has replayed this pass's
        experiment by then. Waits for its job (the queue, products/twin_queue) to end, so that
        twind's RSS is read at the same point of every pass; (state, seconds waited)."""
        t0 = time.monotonic()
        path = f"{self.work}/twin_queue.sqlite"
        state = "none"
        while time.monotonic() - t0 < self.a.pass_timeout_s:
            try:
                with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as db:
                    r = db.execute("SELECT state FROM twin_jobs WHERE dds_pass_id = ?", (dds_pass_id,)).fetchone()
                state = r[0] if r else "none"
            except sqlite3.Error:
                state = "none"
            if state in ("done", "failed") or (state == "none" and time.monotonic() - t0 > 15):
                break
            time.sleep(0.5)
        return state, time.monotonic() - t0

    def stop_persistent(self):
        for d in self.persistent.values():
            d.stop(timeout_s=120)

    def run_pass(self, index, rate_x, pass_file, link_bps, twin_after):
        """One pass through the daemons; returns its row of measurements."""
        a = self.a
        d = f"{self.work}/pass{index:03d}"
        os.makedirs(d)
        name = f"BENCH-{index:03d}"
        sender = PacedSender(pass_file, link_bps / 8.0 * rate_x)
        dds = dds_section(a.domain, self.cyclone)
        cfgs = {
            "ingestd": f'[ingestd]\nsource = "tcp://127.0.0.1:{sender.port}"\npass_id = {index}\n'
                       f'pass_name = "{name}"\nraw_archive = "pass.cadu"\nexit_after_pass = false\n',
            "archiverd": f'[archiverd]\nproduct = "pass.h5"\ncatalogue = "{self.work}/catalogue.sqlite"\n'
                         f'pass_name = "{name}"\npass_id = {index}\nreconstruct_wait_s = 300\nanomalies_wait_s = 120\n',
            "reconstructd": f'[reconstructd]\nproduct = "pass.h5"\npass_id = {index}\n',
            "checkd": f'[checkd]\npass_name = "{name}"\npass_id = {index}\nproduct_wait_s = 120\n',
        }
        for k, v in cfgs.items():
            with open(f"{d}/{k}.toml", "w") as f:
                f.write(v + dds)
        order = ["reconstructd", "checkd", "archiverd", "ingestd"]  # as deploy/demo_pass_dds.sh
        ds = {k: Daemon(k, [self.bin(k), f"{d}/{k}.toml"], f"{d}/{k}.log", a.nice) for k in order}
        sender.start()
        t0 = time.monotonic()
        every = list(ds.values()) + list(self.persistent.values())
        ok = ds["archiverd"].wait(a.pass_timeout_s, every) and ds["reconstructd"].wait(60, every)
        t_archived = time.monotonic()
        ds["ingestd"].stop()
        ds["checkd"].wait(60, every)
        for x in ds.values():
            x.stop(signal.SIGKILL, 5)
        sender.join(5)
        if "twind" in self.persistent:
            row_twin = self.wait_twin_job(index)
        twin = None
        if twin_after:
            with open(f"{d}/twind.toml", "w") as f:
                f.write(f'[twind]\nqueue = "{d}/twin_queue.sqlite"\nbed_library = "{a.beds}"\n'
                        f'threads = 1\nexit_when_idle = true\n' + dds)
            twin = Daemon("twind", [self.bin("twind"), f"{d}/twind.toml", "--enqueue", f"{d}/pass.h5"],
                          f"{d}/twind.log", a.nice)
            twin.wait(a.pass_timeout_s)
            twin.stop(signal.SIGKILL, 5)
        row = {"pass": index, "rate_x": rate_x, "ok_exit": ok}
        if "twind" in self.persistent:
            row["twin_job"], row["twin_wait_s"] = row_twin
        wall = (sender.t_end or time.monotonic()) - (sender.t_start or t0)
        row["stream_s"] = wall
        row["achieved_x"] = sender.sent * 8.0 / link_bps / wall if wall > 0 else 0.0
        row["pass_wall_s"] = t_archived - t0
        row["archived_after_s"] = t_archived - (sender.t_end or t_archived)
        row["sent"] = sender.sent
        row["blocked_s"] = sender.blocked_s
        row["sender_error"] = sender.error
        raw = f"{d}/pass.cadu"
        row["raw_bytes"] = os.path.getsize(raw) if os.path.exists(raw) else 0
        missing = {}
        try:
            with open(f"{d}/pass.h5.missing.json") as f:
                missing = json.load(f)
        except (OSError, ValueError):
            pass
        row["missing_packets"] = missing.get("missing_packet_count", -1)
        row["missing_images"] = missing.get("missing_image_count", -1)
        prod = info(self.aosat, f"{d}/pass.h5") or {}
        row["samples"] = prod.get("samples_total", -1)
        row["images"] = prod.get("images", {}).get("total", -1)
        row["reconstructed"] = subprocess.run(["h5ls", f"{d}/pass.h5/reconstruct"],
                                              capture_output=True).returncode == 0
        row["daemons"] = {k: {"rc": x.rc, "cpu_s": x.cpu_s, "rss_mb": (x.maxrss_kb or 0) / 1024.0}
                          for k, x in ds.items()}
        if twin:
            row["daemons"]["twind"] = {"rc": twin.rc, "cpu_s": twin.cpu_s,
                                       "rss_mb": (twin.maxrss_kb or 0) / 1024.0,
                                       "wall_s": (twin.t_exit or time.monotonic()) - twin.t0}
        for k, x in self.persistent.items():
            if x.poll():
                row["daemons"][k] = {"rc": x.rc, "cpu_s": x.cpu_s, "rss_mb": None}
            else:
                cpu, rss = x.live_usage()
                row["daemons"][k] = {"rc": None, "cpu_s": cpu, "rss_mb": rss / 1024.0}
        # Disk: the raw archive always goes; the product stays while a running twind may replay it.
        for f in ("pass.cadu",) if self.persistent else ("pass.cadu", "pass.h5"):
            if not a.keep and os.path.exists(f"{d}/{f}"):
                os.remove(f"{d}/{f}")
        return row


def judge(row, ref):
    """(kept_up, lossless, why): why names every shortfall."""
    why = []
    kept_up = row["achieved_x"] >= 0.97 * row["rate_x"] and row["ok_exit"]
    if row["achieved_x"] < 0.97 * row["rate_x"]:
        why.append(f"rate {row['achieved_x']:.1f}x < 97% of {row['rate_x']:g}x")
    if not row["ok_exit"]:
        why.append("archiver/reconstructor did not finish in time")
    lossless = True
    if row["sender_error"]:
        why.append("sender: " + row["sender_error"])
        lossless = False
    if row["raw_bytes"] != row["sent"] or row["sent"] != ref["bytes"]:
        why.append(f"raw archive {row['raw_bytes']} of {ref['bytes']} bytes")
        lossless = False
    if row["samples"] != ref["samples"] or row["images"] != ref["images"]:
        why.append(f"product {row['samples']}/{ref['samples']} samples, "
                   f"{row['images']}/{ref['images']} images")
        lossless = False
    if row["missing_packets"] != 0 or row["missing_images"] != 0:
        why.append(f"missing report {row['missing_packets']} packets {row['missing_images']} images")
        lossless = False
    if not row["reconstructed"]:
        why.append("no /reconstruct")
    return kept_up, lossless, "; ".join(why)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["load", "soak"])
    p.add_argument("--build", required=True)
    p.add_argument("--work", required=True)
    p.add_argument("--cyclone", required=True)
    p.add_argument("--pass-s", type=float, default=120.0)
    p.add_argument("--rates", default="10,20,40,80,160,320")
    p.add_argument("--rate-x", type=float, default=10.0)
    p.add_argument("--passes", type=int, default=50)
    p.add_argument("--domain", type=int, default=150)
    p.add_argument("--nice", type=int, default=0)
    p.add_argument("--twin", type=int, default=1)
    p.add_argument("--beds", default="")
    p.add_argument("--pass-timeout-s", type=float, default=600.0)
    p.add_argument("--keep", action="store_true")
    p.add_argument("--qos", default="", help="QoS file for every daemon (default: the embedded one)")
    p.add_argument("--json-out", required=True)
    a = p.parse_args()
    a.beds = a.beds or os.path.join(a.work, "beds")
    global QOS_FILE
    QOS_FILE = os.path.abspath(a.qos) if a.qos else ""
    aosat = os.path.join(a.build, "services", "aosat", "aosat")
    with open(os.path.join(os.path.dirname(__file__), "..", "..", "configs", "emulator.toml"), "rb") as f:
        link_bps = tomllib.load(f)["pass"]["bit_rate_bps"]

    # The pass, emulated once, and its reference product (aosat ingest of the same bytes).
    pass_file = f"{a.work}/pass.cadu"
    subprocess.run([aosat, "emulate", "--out", pass_file, "--duration", str(a.pass_s), "--quiet"], check=True)
    subprocess.run([aosat, "ingest", pass_file, "--out", f"{a.work}/reference.h5"], check=True,
                   stdout=subprocess.DEVNULL)
    r = info(aosat, f"{a.work}/reference.h5")
    ref = {"bytes": os.path.getsize(pass_file), "samples": r["samples_total"], "images": r["images"]["total"]}
    log(f"pass of {a.pass_s:.0f} s: {ref['bytes']} bytes, {ref['samples']} samples, {ref['images']} images; "
        f"link {link_bps:.3g} bit/s")

    st = Station(a)
    rows = []
    if a.mode == "load":
        for k in [float(x) for x in a.rates.split(",")]:
            log(f"pass at {k:g}x")
            row = st.run_pass(len(rows) + 1, k, pass_file, link_bps, twin_after=bool(a.twin) and not rows)
            row["kept_up"], row["lossless"], row["why"] = judge(row, ref)
            rows.append(row)
            log(f"  {k:g}x: achieved {row['achieved_x']:.1f}x, lossless {row['lossless']}, {row['why']}")
            if not (row["kept_up"] and row["lossless"]):
                break
    else:
        st.start_persistent()
        time.sleep(1.0)
        for i in range(1, a.passes + 1):
            row = st.run_pass(i, a.rate_x, pass_file, link_bps, twin_after=False)
            row["kept_up"], row["lossless"], row["why"] = judge(row, ref)
            rows.append(row)
            log(f"pass {i}/{a.passes}: {row['pass_wall_s']:.1f} s, lossless {row['lossless']} {row['why']}")
        # twind replays each announced pass's experiment: let it finish the last before stopping.
        st.stop_persistent()
    with open(a.json_out, "w") as f:
        json.dump({"qos": QOS_FILE, "link_bps": link_bps, "pass_s": a.pass_s, "reference": ref, "rows": rows,
                   "persistent_exit": {k: x.rc for k, x in st.persistent.items()}}, f, indent=1)


if __name__ == "__main__":
    main()
