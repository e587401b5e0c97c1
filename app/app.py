"""``panel serve app/app.py``: one dashboard per browser session."""

import sys
from pathlib import Path

# ``panel serve app/app.py`` puts app/ first on sys.path, where this very file would shadow the package.
_ROOT = str(Path(__file__).resolve().parent.parent)
if sys.path[:1] != [_ROOT]:
    sys.path.insert(0, _ROOT)
if getattr(sys.modules.get("app"), "__path__", None) is None:
    sys.modules.pop("app", None)

from app.dashboard import create_dashboard  # noqa: E402
from app.transport import install as install_transport  # noqa: E402

install_transport()  # process-wide and idempotent: the first session's run applies it
create_dashboard().servable(title="IMC-PID tuning")
