"""Process memory from Linux /proc (0 or False where unavailable): what the env and
scale rows report."""

from __future__ import annotations


def status_mib(field: str) -> float:
    """A memory line of /proc/self/status (`VmRSS`, `VmHWM`) in MiB; 0 where unavailable."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(f"{field}:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def rss_mib() -> float:
    """Resident memory of this process in MiB (Linux /proc; 0 where unavailable)."""
    return status_mib("VmRSS")


def reset_peak_rss() -> bool:
    """Restart this process's peak resident set (`VmHWM`) from its current size (Linux
    /proc/self/clear_refs); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
    except OSError:
        return False
    return True
