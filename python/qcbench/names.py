"""Per-run names, as ``processes/runtime/src/names.rs`` builds them: from the run id the
iceoryx2 file prefix ``qcb_<ID>_``, the iceoryx2 root ``$QCB_IOX_BASE/<ID>`` (default base
``/tmp/iceoryx2/qcb``) and the service names ``qcb/<ID>/v1/<topic>``.

Imports nothing but the standard library (the iceoryx2 config is built in ``stage.py``).
"""

import os
import re

from .wire import WIRE_VERSION

DEFAULT_IOX_BASE = "/tmp/iceoryx2/qcb"
ENV_IOX_BASE = "QCB_IOX_BASE"
MAX_RUN_ID_LEN = 18

_ID_RE = re.compile(r"^[A-Za-z0-9-]+$")


def validate_run_id(run_id: str) -> None:
    """Raises ``ValueError`` unless the id is 1..=18 of ``[A-Za-z0-9-]`` (as the bench checks)."""
    if not run_id or len(run_id) > MAX_RUN_ID_LEN:
        raise ValueError(f"run id {run_id!r}: must be 1 to {MAX_RUN_ID_LEN} characters")
    if not _ID_RE.match(run_id):
        raise ValueError(f"run id {run_id!r}: only letters, digits and '-' are allowed")


def iox_base() -> str:
    """``$QCB_IOX_BASE`` or the default base of the per-run roots."""
    v = os.environ.get(ENV_IOX_BASE, "")
    return v if v else DEFAULT_IOX_BASE


class RunNames:
    """The names of one run."""

    def __init__(self, run_id: str, base: "str | None" = None):
        validate_run_id(run_id)
        self.run_id = run_id
        self.prefix = f"qcb_{run_id}_"
        self.root = os.path.join(base if base is not None else iox_base(), run_id)
        # <root>/qcb_<id>_<up to 39 digits>.event plus the NUL of sun_path (108 bytes).
        if len(self.root) + 1 + 4 + len(run_id) + 1 + 39 + 6 > 107:
            raise ValueError(f"iceoryx2 root {self.root!r}: too long for unix socket paths")
        self.service_prefix = f"qcb/{run_id}/v{WIRE_VERSION}"

    def service_name(self, topic: str) -> str:
        return f"{self.service_prefix}/{topic}"

    def root_path(self) -> str:
        """The root as iceoryx2 wants it (with the trailing slash, as the Rust side sets it)."""
        return self.root + "/"
