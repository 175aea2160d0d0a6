"""Mesa's fixed-function OpenGL through OSMesa: the first independent witness.

The scene is drawn with legacy OpenGL 2.1 calls from the meshes that
:func:`refshade.tessellate` returns: the same projection and view matrices
(gluPerspective / gluLookAt equivalents, :mod:`refshade.transforms`) loaded with
glLoadMatrixd, lights set by glLight right after the view matrix (so their
positions are world coordinates, as in refshade), glLightModel, glMaterial per
run of equal material, glColorMaterial with vertex colours, glShadeModel.

Known differences, which the comparison accounts for and the tests show exactly:

* shininess above 128 is not accepted by OpenGL (GL_INVALID_VALUE): such a
  scene is "not applicable";
* the spot cone: Mesa tests ``cos(cutoff) < -l.s`` (strict), the specification
  and refshade ``>=``; only a point exactly on the cone differs;
* Mesa 22.3's shininess-0 path, when a light is attenuated (positional with
  k != (1, 0, 0)) or a spot, evaluates the specular as ``(n.l)^(n.l)`` instead
  of 1 (ffvertex_prog.c fills every component of LIT's input with n.l);
  refshade follows the specification;
* rounding ties: Mesa's pow is polynomial, so a value within ~1e-6 of a
  rounding boundary may land on the other 8-bit level.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import os
from typing import Any

import numpy as np

import refshade
from refshade._files import timed
from refshade._pipeline import render_detailed
from refshade.transforms import look_at, perspective

from .base import Kept, Peer, PeerImage, PeerRow, scene_label
from .compare import LEVEL_BOUNDS, LevelAgreement, level_agreement

INSTALL_HINT = "OSMesa is missing: run ./setup.sh as root (apt-get install libosmesa6) " \
               "and install PyOpenGL >= 3.1.10"
MAX_SHININESS = 128.0


@functools.lru_cache(maxsize=1)
def unavailable() -> str | None:
    """Why the OpenGL harness cannot run here, or None when it can (tries a 1x1 context)."""
    if os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
        return "PYOPENGL_PLATFORM is set to something other than osmesa"
    try:
        from OpenGL import osmesa
        context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not context:
            return INSTALL_HINT
        osmesa.OSMesaDestroyContext(context)
    except Exception as exc:  # ImportError, or PyOpenGL's null-function errors without libOSMesa
        return f"{INSTALL_HINT} ({type(exc).__name__}: {exc})"
    return None


def _can_render(scene: refshade.Scene, method: str) -> str | None:
    """None when Mesa can render ``scene`` with ``method`` like for like, else the reason."""
    if scene.shading.color_mode == "index":
        return ("colour-index lighting (Mesa has no colour-index visuals: OSMesa cannot make a "
                "GL_COLOR_INDEX context current)")
    if unavailable():
        return unavailable()
    if method not in ("gouraud", "flat"):
        return f"OpenGL's fixed function has no per-pixel lighting ({method!r})"
    for i, mesh in enumerate(refshade.tessellate(scene)):
        for m in (*mesh.materials, *mesh.back_materials):
            if m.shininess > MAX_SHININESS:
                return (f"objects[{i}]: shininess {m.shininess:g} > 128, which OpenGL refuses "
                        "(GL_INVALID_VALUE)")
    return None


_COLOR_FACE = {"front": "GL_FRONT", "back": "GL_BACK", "front_and_back": "GL_FRONT_AND_BACK"}
_COLOR_MODE = {"emission": "GL_EMISSION", "ambient": "GL_AMBIENT", "diffuse": "GL_DIFFUSE",
               "specular": "GL_SPECULAR", "ambient_and_diffuse": "GL_AMBIENT_AND_DIFFUSE"}


def _set_material(GL, face, material: refshade.Material) -> None:
    GL.glMaterialfv(face, GL.GL_AMBIENT, material.ambient)
    GL.glMaterialfv(face, GL.GL_DIFFUSE, material.diffuse)
    GL.glMaterialfv(face, GL.GL_SPECULAR, material.specular)
    GL.glMaterialfv(face, GL.GL_EMISSION, material.emission)
    GL.glMaterialf(face, GL.GL_SHININESS, material.shininess)


class Renderer:
    """An OSMesa context kept for repeated draws of one scene (the benchmark times
    :meth:`draw`; :func:`render` is the one-shot form)."""

    def __init__(self, scene: refshade.Scene, method: str = "gouraud"):
        reason = _can_render(scene, method)
        if reason:
            raise RuntimeError(reason)
        from OpenGL import GL, osmesa

        self.GL, self.osmesa = GL, osmesa
        self.scene, self.method = scene, method
        self.width, self.height = scene.image.width, scene.image.height
        self.context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not self.context:
            raise RuntimeError("OSMesaCreateContextExt failed")
        self.buffer = (ctypes.c_ubyte * (self.width * self.height * 4))()   # outlives draws
        self.meshes = refshade.tessellate(scene)
        self.float32_meshes = [dataclasses.replace(
            m, positions=m.positions.astype(np.float32), normals=m.normals.astype(np.float32),
            colors=None if m.colors is None else m.colors.astype(np.float32)) for m in self.meshes]

    def draw(self) -> PeerImage:
        """One frame: Mesa's 8-bit image and the pixels a triangle covered (depth < 1)."""
        GL = self.GL
        if not self.osmesa.OSMesaMakeCurrent(self.context, self.buffer, GL.GL_UNSIGNED_BYTE,
                                             self.width, self.height):
            raise RuntimeError("OSMesaMakeCurrent failed")
        _draw(GL, self.scene, self.method, self.width, self.height, self.meshes)
        GL.glFinish()
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        rgb = GL.glReadPixels(0, 0, self.width, self.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        depth = GL.glReadPixels(0, 0, self.width, self.height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
        image = np.frombuffer(rgb, dtype=np.uint8).reshape(self.height, self.width, 3)[::-1].copy()
        depth = np.asarray(depth, dtype=np.float32).reshape(self.height, self.width)[::-1]
        return PeerImage(image=image, covered=depth < 1.0)

    def frame(self) -> np.ndarray:
        """One frame as an application draws it, for timing: float32 vertex arrays, clear,
        draw, finish and the colour read back (no depth read, no copies for cross-checks)."""
        GL = self.GL
        if not self.osmesa.OSMesaMakeCurrent(self.context, self.buffer, GL.GL_UNSIGNED_BYTE,
                                             self.width, self.height):
            raise RuntimeError("OSMesaMakeCurrent failed")
        _draw(GL, self.scene, self.method, self.width, self.height, self.float32_meshes)
        GL.glFinish()
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        return GL.glReadPixels(0, 0, self.width, self.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)

    def close(self) -> None:
        if self.context:
            self.osmesa.OSMesaDestroyContext(self.context)
            self.context = None


def _draw(GL, scene: refshade.Scene, method: str, width: int, height: int, meshes) -> None:
    cam = scene.camera
    GL.glViewport(0, 0, width, height)
    GL.glDisable(GL.GL_DITHER)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LESS)
    GL.glClearColor(*scene.image.background, 1.0)
    GL.glClearDepth(1.0)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glMatrixMode(GL.GL_PROJECTION)
    if cam.orthographic:                  # glOrtho itself, so that Mesa builds its own matrix
        half_h = cam.height / 2.0
        GL.glLoadIdentity()
        GL.glOrtho(-half_h * width / height, half_h * width / height, -half_h, half_h,
                   cam.near, cam.far)
    else:
        GL.glLoadMatrixd(perspective(cam.fovy, width / height, cam.near, cam.far).T.ravel())
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadMatrixd(look_at(cam.eye, cam.target, cam.up).T.ravel())

    GL.glEnable(GL.GL_LIGHTING)
    lm = scene.light_model
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, lm.ambient)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, int(lm.local_viewer))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, int(lm.two_side))
    for i, light in enumerate(scene.lights):
        gl_light = GL.GL_LIGHT0 + i
        GL.glEnable(gl_light)
        GL.glLightfv(gl_light, GL.GL_POSITION, light.position)
        GL.glLightfv(gl_light, GL.GL_AMBIENT, light.ambient)
        GL.glLightfv(gl_light, GL.GL_DIFFUSE, [*light.colour("diffuse"), 1.0])
        GL.glLightfv(gl_light, GL.GL_SPECULAR, [*light.colour("specular"), 1.0])
        GL.glLightfv(gl_light, GL.GL_SPOT_DIRECTION, light.spot_direction)
        GL.glLightf(gl_light, GL.GL_SPOT_EXPONENT, light.spot_exponent)
        GL.glLightf(gl_light, GL.GL_SPOT_CUTOFF, light.spot_cutoff)
        GL.glLightf(gl_light, GL.GL_CONSTANT_ATTENUATION, light.constant_attenuation)
        GL.glLightf(gl_light, GL.GL_LINEAR_ATTENUATION, light.linear_attenuation)
        GL.glLightf(gl_light, GL.GL_QUADRATIC_ATTENUATION, light.quadratic_attenuation)

    GL.glShadeModel(GL.GL_FLAT if method == "flat" else GL.GL_SMOOTH)
    if scene.shading.cull != "none":
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK if scene.shading.cull == "back" else GL.GL_FRONT)

    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    for mesh in meshes:
        # double arrays as refshade holds them, or float32 ones (Renderer.frame) as given
        single = mesh.positions.dtype == np.float32
        kind, gl_kind = (np.float32, GL.GL_FLOAT) if single else (np.float64, GL.GL_DOUBLE)
        positions = np.ascontiguousarray(mesh.positions, dtype=kind)
        normals = np.ascontiguousarray(mesh.normals, dtype=kind)
        GL.glVertexPointer(3, gl_kind, 0, positions)
        GL.glNormalPointer(gl_kind, 0, normals)
        use_colors = mesh.color_material is not None and mesh.colors is not None
        if use_colors:
            colors = np.ascontiguousarray(mesh.colors, dtype=kind)
            GL.glEnableClientState(GL.GL_COLOR_ARRAY)
            GL.glColorPointer(4, gl_kind, 0, colors)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.uint32)
        ids = mesh.material_ids
        starts = np.flatnonzero(np.diff(ids, prepend=-1))
        ends = np.append(starts[1:], len(ids))
        for start, end in zip(starts, ends):
            # glMaterial while GL_COLOR_MATERIAL is off, so the tracked slots are not overwritten
            GL.glDisable(GL.GL_COLOR_MATERIAL)
            _set_material(GL, GL.GL_FRONT, mesh.materials[ids[start]])
            _set_material(GL, GL.GL_BACK, mesh.back_materials[ids[start]])
            if use_colors:
                GL.glColorMaterial(getattr(GL, _COLOR_FACE[mesh.color_material.face]),
                                   getattr(GL, _COLOR_MODE[mesh.color_material.mode]))
                GL.glEnable(GL.GL_COLOR_MATERIAL)
            run = np.ascontiguousarray(faces[start:end])
            GL.glDrawElements(GL.GL_TRIANGLES, run.size, GL.GL_UNSIGNED_INT, run)
        if use_colors:
            GL.glDisableClientState(GL.GL_COLOR_ARRAY)
            GL.glDisable(GL.GL_COLOR_MATERIAL)


def like_for_like(scene: refshade.Scene, method: str) -> refshade.Scene:
    """The refshade settings that match what OpenGL computes: Blinn, one sample, GL_FLAT."""
    from refshade._pipeline import with_overrides

    return with_overrides(scene, method=method, specular="blinn", supersample=1, flat="provoking")


def compare_opengl(scene: refshade.Scene, methods: tuple[str, ...] = ("gouraud", "flat"),
                   kept: Kept | None = None) -> list[LevelAgreement]:
    """refshade's Gouraud and GL_FLAT renders against Mesa's, level by level (``kept``
    receives Mesa's Gouraud image and each method's level differences)."""
    results = []
    for method in methods:
        matched = like_for_like(scene, method)
        ours = render_detailed(matched)
        gl = PEER.render(matched, method)
        agreement = level_agreement(scene_label(scene), method, refshade.to_8bit(ours.image),
                                    ours.coverage > 0, gl.image, gl.covered, ours.edge_margin,
                                    ours.image)
        if kept is not None:
            if method == "gouraud":
                kept.images["Mesa fixed function (GL_SMOOTH)"] = gl.image
            title = {"gouraud": "|refshade Gouraud - Mesa|",
                     "flat": "|refshade flat (provoking) - Mesa GL_FLAT|"}[method]
            kept.differences[title] = agreement.difference
        results.append(agreement)
    return results


ROW_BOUNDS = {"<=1 lvl": f">= {LEVEL_BOUNDS['share_within_1']:g}",
              "max lvl": f"<= {LEVEL_BOUNDS['max_levels']}",
              "1 only": f"<= {LEVEL_BOUNDS['share_one_only']:g}",
              "ties": f"<= {LEVEL_BOUNDS['share_edge_ties']:g} of pixels"}


class Mesa(Peer):
    """Mesa's fixed-function OpenGL (llvmpipe, OSMesa): GL_SMOOTH and GL_FLAT."""

    name = "opengl"
    model = ("Mesa computes OpenGL 2.1's fixed-function equation, the same model as refshade's "
             "Gouraud and GL_FLAT renders: what differs is float32 rounding (a level of 255 at "
             "most) and edge ties.")

    def unavailable(self) -> str | None:
        return unavailable()

    def can_render(self, scene: refshade.Scene, method: str) -> str | None:
        return _can_render(scene, method)

    def render(self, scene: refshade.Scene, method: str = "gouraud", **options: Any) -> PeerImage:
        """Draw ``scene`` with Mesa's fixed-function pipeline (GL_SMOOTH or GL_FLAT)."""
        renderer = Renderer(scene, method)
        try:
            image, seconds = timed(renderer.draw)
            image.seconds = seconds
            return image
        finally:
            renderer.close()

    def compare(self, scene: refshade.Scene, kept: Kept | None = None) -> list[PeerRow]:
        """GL_SMOOTH against refshade's Gouraud, GL_FLAT against its ``flat = "provoking"``."""
        rows = []
        for method in ("gouraud", "flat"):
            why_not = self.can_render(scene, method)
            if why_not:
                rows += self.not_applicable(scene, method, why_not)
                continue
            [r], seconds = timed(lambda: compare_opengl(scene, methods=(method,), kept=kept))
            rows.append(PeerRow(scene_label(scene), self.name, method,
                                "pass" if r.passes() else "FAIL",
                                {"<=1 lvl": r.share_within_1, "max lvl": r.max_levels,
                                 "1 only": r.share_one_only, "ties": r.edge_ties},
                                seconds=seconds, bounds=ROW_BOUNDS))
        return rows


PEER = Mesa()
