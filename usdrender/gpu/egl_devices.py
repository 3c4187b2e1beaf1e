"""The EGL devices this machine offers (EGL_EXT_device_enumeration), for `usdrender doctor`.

moderngl's EGL backend (glcontext) renders on device GLCONTEXT_DEVICE_INDEX (default 0) of
this same list, so the index shown is the one to set to pick another GPU."""

from __future__ import annotations

import ctypes
import ctypes.util
import os

EGL_EXTENSIONS = 0x3055
EGL_VENDOR = 0x3053
EGL_DRM_DEVICE_FILE_EXT = 0x3233
EGL_RENDERER_EXT = 0x335F
EGL_DRM_RENDER_NODE_FILE_EXT = 0x3377
MAX_DEVICES = 32


def _library() -> ctypes.CDLL | None:
    for name in ("libEGL.so.1", ctypes.util.find_library("EGL")):
        if not name:
            continue
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def egl_devices() -> tuple[list[dict], str | None]:
    """([{index, extensions, drm_device, render_node, vendor, renderer, software, used}],
    a problem or None). Strings a device does not offer are None."""
    lib = _library()
    if lib is None:
        return [], "libEGL.so.1 not found"
    lib.eglGetProcAddress.restype = ctypes.c_void_p
    lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_address = lib.eglGetProcAddress(b"eglQueryDevicesEXT")
    string_address = lib.eglGetProcAddress(b"eglQueryDeviceStringEXT")
    if not query_address or not string_address:
        return [], "EGL has no device enumeration (EGL_EXT_device_enumeration)"
    query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                             ctypes.POINTER(ctypes.c_int))(query_address)
    device_string = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)(string_address)
    handles = (ctypes.c_void_p * MAX_DEVICES)()
    count = ctypes.c_int(0)
    if not query(MAX_DEVICES, handles, ctypes.byref(count)):
        return [], "eglQueryDevicesEXT failed"
    used = int(os.environ.get("GLCONTEXT_DEVICE_INDEX", "0") or 0)

    def text(handle, name: int) -> str | None:
        value = device_string(handle, name)
        return value.decode("utf-8", "replace") if value else None

    devices = []
    for index in range(count.value):
        handle = handles[index]
        extensions = (text(handle, EGL_EXTENSIONS) or "").split()
        named = "EGL_EXT_device_query_name" in extensions
        devices.append({
            "index": index,
            "used": index == used,
            "software": "EGL_MESA_device_software" in extensions,
            "drm_device": text(handle, EGL_DRM_DEVICE_FILE_EXT)
            if "EGL_EXT_device_drm" in extensions else None,
            "render_node": text(handle, EGL_DRM_RENDER_NODE_FILE_EXT)
            if "EGL_EXT_device_drm_render_node" in extensions else None,
            "vendor": text(handle, EGL_VENDOR) if named else None,
            "renderer": text(handle, EGL_RENDERER_EXT) if named else None,
            "cuda": "EGL_NV_device_cuda" in extensions,
            "extensions": extensions,
        })
    return devices, None


def describe(device: dict) -> str:
    """One line: `0 (used): software (Mesa llvmpipe)` or `1: /dev/dri/card1, NVIDIA ...`."""
    what = [p for p in ("software" if device["software"] else None, device["drm_device"],
                        device["vendor"], device["renderer"], "CUDA" if device["cuda"] else None) if p]
    used = " (used)" if device["used"] else ""
    return f"{device['index']}{used}: {', '.join(what) or 'a device that names nothing'}"
