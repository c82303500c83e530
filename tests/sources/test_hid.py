"""Vive HID discovery: the real hidapi module (no devices on this machine) and a fake list."""
import hid

from virtooair.sources import hid_discovery as hd


def test_real_hidapi_enumerates_without_error():
    devs, problem = hd.enumerate_vive()
    assert problem is None
    assert all(d.vendor_id in hd.VENDORS for d in devs)
    # and the real module is what it uses by default
    assert hd.from_infos(hid.enumerate(0x28DE, 0)) == [d for d in devs if d.vendor_id == 0x28DE]


FAKE = [
    {"path": b"/dev/hidraw3", "vendor_id": 0x28DE, "product_id": 0x2101, "serial_number": "4A1B2C3D",
     "release_number": 0x0100, "manufacturer_string": "Valve", "product_string": "Watchman Dongle",
     "usage_page": 0xFF00, "usage": 1, "interface_number": 0},
    {"path": b"/dev/hidraw4", "vendor_id": 0x28DE, "product_id": 0x2101, "serial_number": "4A1B2C3D",
     "release_number": 0x0100, "manufacturer_string": "Valve", "product_string": "Watchman Dongle",
     "usage_page": 0xFF00, "usage": 1, "interface_number": 1},
    {"path": b"/dev/hidraw5", "vendor_id": 0x0BB4, "product_id": 0x2C87, "serial_number": "",
     "release_number": 0x0200, "manufacturer_string": "HTC", "product_string": "HTC Vive",
     "usage_page": 0xFF00, "usage": 1, "interface_number": 0},
    {"path": b"/dev/hidraw6", "vendor_id": 0x28DE, "product_id": 0x7777, "serial_number": "X1",
     "release_number": 1, "manufacturer_string": None, "product_string": None, "usage_page": 0, "usage": 0,
     "interface_number": -1},
    {"path": b"/dev/hidraw1", "vendor_id": 0x046D, "product_id": 0xC52B, "serial_number": "",
     "manufacturer_string": "Logitech", "product_string": "USB Receiver", "interface_number": 2},
]


def test_fake_list_is_filtered_merged_and_named():
    calls = []

    def enum(vid=0, pid=0):
        calls.append((vid, pid))
        return [d for d in FAKE if d["vendor_id"] == vid]
    devs, problem = hd.enumerate_vive(enum)
    assert problem is None and sorted(calls) == [(0x0BB4, 0), (0x28DE, 0)]
    assert [d.usb_id for d in devs] == ["0bb4:2c87", "28de:2101", "28de:7777"]
    vive, dongle, unknown = devs
    assert vive.product == "HTC Vive" and vive.kind.startswith("Vive headset") and vive.vendor == "HTC"
    assert dongle.serial == "4A1B2C3D" and dongle.interfaces == [0, 1] and len(dongle.paths) == 2
    assert "Watchman" in dongle.describe() and "4A1B2C3D" in dongle.describe()
    assert unknown.product == "" and "unknown" in unknown.describe()


def test_enumeration_failure_is_reported_not_raised():
    def enum(vid=0, pid=0):
        raise OSError("permission denied")
    devs, problem = hd.enumerate_vive(enum)
    assert devs == [] and "permission denied" in problem
