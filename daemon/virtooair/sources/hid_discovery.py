"""Find Vive hardware on USB through hidapi (the ``hid`` module), SteamVR or not.

Lists HTC (VID 0x0bb4) and Valve (VID 0x28de) HID devices — headsets, wired
controllers/trackers and the Watchman radio dongles the wireless ones pair with — with
product strings and serial numbers.  One physical device exposes several HID
interfaces; they are merged into one entry.  ``virtooair doctor`` prints these so a
user can tell "SteamVR does not see it" from "it is not plugged in / no permission".
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Final

VENDORS: Final[dict[int, str]] = {0x0BB4: "HTC", 0x28DE: "Valve"}

# Product ids seen on Vive-family hardware (libsurvive / OpenHMD device tables).  Only a
# hint for the kind: the device's own product string is shown next to it.
KNOWN_PRODUCTS: Final[dict[tuple[int, int], str]] = {
    (0x0BB4, 0x2C87): "Vive headset (main board)",
    (0x0BB4, 0x0306): "Vive Pro headset (main board)",
    (0x0BB4, 0x0309): "Vive Pro headset (main board)",
    (0x28DE, 0x2000): "headset lighthouse receiver",
    (0x28DE, 0x2012): "Vive controller (USB)",
    (0x28DE, 0x2022): "Vive tracker (USB)",
    (0x28DE, 0x2101): "Watchman dongle (wireless controller/tracker receiver)",
    (0x28DE, 0x2102): "Watchman dongle (wireless controller/tracker receiver)",
    (0x28DE, 0x2300): "Valve Index headset",
}


@dataclass
class HidDevice:
    vendor_id: int
    product_id: int
    vendor: str
    product: str              # the device's product string ("" if it gave none)
    kind: str                 # from KNOWN_PRODUCTS, else "unknown Vive-family device"
    serial: str
    manufacturer: str
    interfaces: list[int] = field(default_factory=list)
    paths: list[str] = field(default_factory=list)

    @property
    def usb_id(self) -> str:
        return f"{self.vendor_id:04x}:{self.product_id:04x}"

    def describe(self) -> str:
        name = self.product or self.kind
        extra = f" ({self.kind})" if self.product and self.kind != name else ""
        return f"{self.usb_id} {self.vendor} {name}{extra}, serial {self.serial or '?'}"


def _text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bytes):
        v = v.decode("utf-8", "replace")
    return str(v).strip().strip("\x00")


def from_infos(infos: Iterable[dict]) -> list[HidDevice]:
    """hid.enumerate()-style dicts → merged Vive-family devices, sorted by USB id and serial."""
    out: dict[tuple[int, int, str], HidDevice] = {}
    for d in infos:
        try:
            vid, pid = int(d.get("vendor_id", 0)), int(d.get("product_id", 0))
        except (TypeError, ValueError):
            continue
        if vid not in VENDORS:
            continue
        serial = _text(d.get("serial_number"))
        key = (vid, pid, serial)
        dev = out.get(key)
        if dev is None:
            dev = out[key] = HidDevice(vid, pid, VENDORS[vid], _text(d.get("product_string")),
                                       KNOWN_PRODUCTS.get((vid, pid), "unknown Vive-family device"),
                                       serial, _text(d.get("manufacturer_string")))
        iface = d.get("interface_number")
        if isinstance(iface, int) and iface not in dev.interfaces:
            dev.interfaces.append(iface)
        path = _text(d.get("path"))
        if path:
            dev.paths.append(path)
        if not dev.product:
            dev.product = _text(d.get("product_string"))
    return sorted(out.values(), key=lambda x: (x.vendor_id, x.product_id, x.serial))


def enumerate_vive(enum: Callable[..., list[dict]] | None = None) -> tuple[list[HidDevice], str | None]:
    """(devices, problem): problem says why enumeration itself failed (no hidapi, ...)."""
    if enum is None:
        try:
            import hid
        except ImportError as e:
            return [], f"the hidapi package cannot be imported: {e} (pip install hidapi)"
        enum = hid.enumerate
    infos: list[dict] = []
    try:
        for vid in VENDORS:
            infos += list(enum(vid, 0))
    except Exception as e:  # hidapi raises OSError/IOError variants depending on the backend
        return [], f"HID enumeration failed: {e}"
    return from_infos(infos), None
