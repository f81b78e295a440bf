"""Coarse copies of the visual meshes (arm, objects): TinyRenderer's cost per image grows with the triangles it is given."""

import atexit
import os
import re
import shutil
import tempfile

import numpy as np

from sb3_jsrl.envs.kuka.assets import asset

ARM_SDF = "kuka_iiwa/kuka_with_gripper2.sdf"
# Vertices within one cell of this size (m) merge. In the 48x48 image a pixel is ~1.5 cm at the arm and the tray: the
# arm's links (~10 cm thick) keep their outline at 4 cm cells, the objects (5-8 pixels across) at 2 cm.
COARSE_CELL = 0.04
OBJECT_CELL = 0.02
_ARM_LINK_MESHES = [f"meshes/link_{link}.obj" for link in range(8)]
_generated: dict[str, str] = {}


def _read_obj(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """
    :return: vertices (n, 3), normals (m, 3), and per triangle corner the vertex and normal indices (k, 3) each
        (normal indices ``None`` when the faces have no normals)
    """
    with open(path) as file:
        lines = file.read().splitlines()
    vertices, normals = (
        np.fromstring(" ".join(" ".join(line.split()[1:4]) for line in lines if line.startswith(prefix)), sep=" ")
        for prefix in ("v ", "vn ")
    )
    vertices, normals = vertices.reshape(-1, 3), normals.reshape(-1, 3)
    faces = [line.split()[1:] for line in lines if line.startswith("f ")]
    # Fan-triangulate polygons; then all corners at once (the objects are generated at run time, ~900 of them).
    corners = [corner for face in faces for i in range(1, len(face) - 1) for corner in (face[0], face[i], face[i + 1])]
    slashes = {corner.count("/") for corner in corners}
    if len(slashes) != 1:
        raise ValueError(f"{path}: expected every face corner in one form (v, v/vt, v//vn or v/vt/vn)")
    fields = slashes.pop() + 1
    numbers = np.fromstring(" ".join(corners).replace("//", "/0/").replace("/", " "), dtype=np.int64, sep=" ") - 1
    numbers = numbers.reshape(-1, 3, fields)
    return vertices, normals, numbers[:, :, 0], numbers[:, :, 2] if fields == 3 else None


def decimate(path: str, cell: float) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """
    Vertex clustering: the vertices in each cubic cell become one (their mean, with the mean of their normals);
    triangles that collapse are dropped, duplicates kept once.

    :param path: a Wavefront OBJ file (its vertices finite numbers, else ValueError), with vertex normals on every
        face (``f v//vn`` or ``f v/vt/vn``) or on none
        (``f v v v``: pybullet then shades each face flat, and so it does the coarse copy)
    :param cell: the cell size in the mesh's units
    :return: vertices (n, 3), unit normals (n, 3) or ``None`` (no normals in the file) and triangles (k, 3) of the
        coarse mesh
    """
    vertices, normals, vertex_ids, normal_ids = _read_obj(path)
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"{path}: some vertices are not finite numbers")
    _, cluster = np.unique(_row_keys(np.floor(vertices / cell).astype(np.int64)), return_inverse=True)
    count = int(cluster.max()) + 1
    merged = np.zeros((count, 3))
    np.add.at(merged, cluster, vertices)
    merged /= np.bincount(cluster, minlength=count)[:, None]
    merged_normals = None
    if normal_ids is not None:
        merged_normals = np.zeros((count, 3))
        np.add.at(merged_normals, cluster[vertex_ids.ravel()], normals[normal_ids.ravel()])
        merged_normals /= np.maximum(np.linalg.norm(merged_normals, axis=1, keepdims=True), 1e-12)
    triangles = cluster[vertex_ids]
    first, second, third = triangles.T
    triangles = triangles[(first != second) & (second != third) & (first != third)]
    _, first = np.unique(_row_keys(np.sort(triangles, axis=1)), return_index=True)
    return merged, merged_normals, triangles[np.sort(first)]


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """:return: one int64 per row of a small non-negative-offset integer array (n, 3), in the rows' lexicographic order"""
    # np.unique(axis=0) sorts structured views, several times slower than sorting these keys.
    shifted = rows - rows.min(axis=0)
    extent = shifted.max(axis=0) + 1
    return (shifted[:, 0] * extent[1] + shifted[:, 1]) * extent[2] + shifted[:, 2]


def _write_obj(path: str, vertices: np.ndarray, normals: np.ndarray | None, triangles: np.ndarray) -> None:
    with open(path, "w") as file:
        file.writelines(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in vertices)
        if normals is None:
            file.writelines(f"f {a} {b} {c}\n" for a, b, c in triangles + 1)
            return
        file.writelines(f"vn {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in normals)
        file.writelines(f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in triangles + 1)


def _folder() -> str:
    """:return: this process's folder of generated meshes (created at the first call, deleted at exit)"""
    if "folder" not in _generated:
        folder = tempfile.mkdtemp(prefix="sb3_jsrl_kuka_")
        atexit.register(shutil.rmtree, folder, True)
        _generated["folder"] = folder
    return _generated["folder"]


def coarse_arm_sdf() -> str:
    """
    The arm's SDF with its link meshes drawn coarse (``COARSE_CELL``); collision meshes, inertias and joints are the
    original's, so the arm moves exactly as the original does. Generated once per process into a temporary folder
    (deleted at exit) from ``pybullet_data``'s files.

    :return: the path of the generated SDF
    """
    if "sdf" not in _generated:
        folder = _folder()
        source_folder = os.path.dirname(asset(ARM_SDF))
        with open(asset(ARM_SDF)) as file:
            sdf = file.read()
        for mesh in _ARM_LINK_MESHES:
            coarse = os.path.join(folder, os.path.basename(mesh))
            _write_obj(coarse, *decimate(os.path.join(source_folder, mesh), COARSE_CELL))
            sdf = sdf.replace(f"<uri>{mesh}</uri>", f"<uri>{coarse}</uri>")
        # Every other mesh (collision, gripper) is the original, found from the new folder by its absolute path.
        sdf = re.sub(r"<uri>/?meshes/", f"<uri>{source_folder}/meshes/", sdf)
        path = os.path.join(folder, "kuka_with_gripper2_coarse.sdf")
        with open(path, "w") as file:
            file.write(sdf)
        _generated["sdf"] = path
    return _generated["sdf"]


def coarse_object_urdf(urdf: str) -> str:
    """
    A copy of one of ``pybullet_data``'s random objects whose visual mesh is coarse (``OBJECT_CELL``); its collision
    mesh, mass, inertia and contact parameters are the original's. Generated at the first call per object and
    process, into the same temporary folder as :func:`coarse_arm_sdf`.

    :param urdf: the object's URDF file (one link, one ``<visual>`` with one OBJ ``<mesh>``)
    :return: the path of the generated URDF
    """
    if urdf not in _generated:
        with open(urdf) as file:
            text = file.read()
        visual = re.search(r"<visual>.*?</visual>", text, re.DOTALL)
        mesh = re.search(r'<mesh\s+filename="([^"]+\.obj)"\s+scale="([^" ]+)[^"]*"', visual.group(0)) if visual else None
        if visual is None or mesh is None:
            raise ValueError(f"{urdf}: expected one <visual> with an OBJ <mesh filename=... scale=...>")
        source = os.path.join(os.path.dirname(urdf), mesh.group(1))
        try:
            coarse_mesh = decimate(source, OBJECT_CELL / float(mesh.group(2)))
        except ValueError:
            # pybullet_data's random_urdfs/168 has only NaN vertices (it is drawn as nothing): it stays as it is.
            _generated[urdf] = urdf
            return urdf
        stem = os.path.splitext(os.path.basename(urdf))[0]
        coarse = os.path.join(_folder(), f"{stem}_coarse.obj")
        _write_obj(coarse, *coarse_mesh)
        coarse_visual = visual.group(0).replace(f'filename="{mesh.group(1)}"', f'filename="{coarse}"')
        # The collision mesh keeps its relative file name: point it at the original from the new folder.
        text = text[: visual.start()] + coarse_visual + text[visual.end() :]
        text = text.replace(f'filename="{mesh.group(1)}"', f'filename="{source}"')
        path = os.path.join(_folder(), f"{stem}_coarse.urdf")
        with open(path, "w") as file:
            file.write(text)
        _generated[urdf] = path
    return _generated[urdf]
