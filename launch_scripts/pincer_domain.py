"""ROS_DOMAIN_IDs that no other graph on this host uses.

A tool that brings its own graph up (launch_scripts/trial, the --graph evaluations, the tests) takes a domain with
`claim()`. A domain is taken when this process holds its lease and no DDS participant on this host listens in it:

- the lease is an exclusive `flock` on `<runtime dir>/pincer-domains/<id>.lock`, held while the process lives
  (the kernel drops it when the process ends, however it ends), so two Pincer tools that start at once never take
  the same domain;
- a participant listens in domain d when a UDP socket on this host is bound to the domain's discovery
  multicast port, 7400 + 250 d (the DDS spec's default port mapping, which RustDDS, Fast DDS and Cyclone DDS
  follow; every participant binds it), as /proc/net/udp and udp6 list them. This sees graphs that were not
  started by Pincer (a `ros2` tool, another user's nodes) too.

`in_use(d)` is the second check alone: a tool given a domain through ROS_DOMAIN_ID uses it as given and warns
when another graph is there (two simulators in one domain mix their clocks, joint states and services).
"""
import fcntl
import os

#: ROS 2's domain ids with default ports below 65536 (the DDS port mapping: 7400 + 250 d + offsets).
MAX_DOMAIN = 232


def discovery_port(domain: int) -> int:
    """The domain's SPDP multicast port, PB + DG d with the spec's defaults (PB 7400, DG 250, d0 0)."""
    return 7400 + 250 * domain


def bound_udp_ports() -> set[int]:
    """The local ports of this host's UDP sockets (IPv4 and IPv6), read from /proc/net/udp*."""
    ports = set()
    for path in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(path) as f:
                next(f, None)  # the header
                for line in f:
                    fields = line.split()
                    if len(fields) > 1 and ":" in fields[1]:
                        ports.add(int(fields[1].rsplit(":", 1)[1], 16))
        except OSError:
            continue
    return ports


def in_use(domain: int) -> bool:
    """True when a DDS participant on this host listens in `domain`: a UDP socket is bound to its discovery port.
    Read from /proc, not by binding the port: a bind, however brief, would take the port from a participant that
    starts at that moment."""
    return discovery_port(domain) in bound_udp_ports()


def _lock_dir() -> str:
    base = os.environ.get("XDG_RUNTIME_DIR") or "/tmp"
    d = os.path.join(base, f"pincer-domains-{os.getuid()}")
    os.makedirs(d, exist_ok=True)
    return d


class Lease:
    """A claimed domain: `id`, held until `release()` or the process's end."""

    def __init__(self, domain: int, fd: int):
        self.id = domain
        self._fd = fd

    def release(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

    def __repr__(self):
        return f"Lease({self.id})"


def _lock(domain: int):
    """The domain's lock file, locked by this process (its fd), or None when another process holds it."""
    fd = os.open(os.path.join(_lock_dir(), f"{domain}.lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _try_lease(domain: int):
    fd = _lock(domain)
    if fd is None:
        return None
    if in_use(domain):
        os.close(fd)
        return None
    return Lease(domain, fd)


def claim(first: int | None = None, lo: int = 1, hi: int = MAX_DOMAIN) -> Lease:
    """The first free domain in [lo, hi], searched from `first` (default: one derived from the pid, so tools that
    start together try different domains first) and wrapping round. Raises RuntimeError when all are taken."""
    if not 0 <= lo <= hi <= MAX_DOMAIN:
        raise ValueError(f"domain range {lo}..{hi} is not within 0..{MAX_DOMAIN}")
    n = hi - lo + 1
    start = (os.getpid() * 7 if first is None else first - lo) % n
    for i in range(n):
        lease = _try_lease(lo + (start + i) % n)
        if lease is not None:
            return lease
    raise RuntimeError(f"every ROS_DOMAIN_ID from {lo} to {hi} is in use on this host (a DDS participant listens "
                       f"in it, or another Pincer tool holds it)")


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description="Which ROS_DOMAIN_IDs have DDS participants on this host (their "
                                 "discovery port is bound), and which a Pincer tool holds.")
    ap.add_argument("domains", nargs="*", type=int, help="domains to check (default: all, 0..232)")
    a = ap.parse_args(argv)
    ids = a.domains or range(MAX_DOMAIN + 1)
    for d in ids:
        if not 0 <= d <= MAX_DOMAIN:
            ap.error(f"domain {d} is not within 0..{MAX_DOMAIN}")
    ports = bound_udp_ports()  # read once for every domain
    busy = [d for d in ids if discovery_port(d) in ports]
    held = []
    for d in ids:
        if d in busy:
            continue
        fd = _lock(d)
        if fd is None:
            held.append(d)
        else:
            os.close(fd)
    print("participants in: " + (", ".join(map(str, busy)) or "none"))
    print("held by a Pincer tool: " + (", ".join(map(str, held)) or "none"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
