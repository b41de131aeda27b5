"""Builds the reader corpus of tests/io.rs (`peer_reader_corpus`): mesh files that other
tools wrote, each with what trimesh and pymeshlab read from it.

    python scripts/reader_corpus.py DIR

Sources (nothing is committed to the repository; `make corpus` runs this into
target/reader-corpus, and reruns reuse the downloads):

- the OpenMesh 1.2.1 source distribution on PyPI (BSD-3-Clause): its reader test files, OBJ,
  PLY (ASCII and binary, custom properties, extra elements, face colours, point clouds, one
  written by MeshLab) and STL (ASCII and binary);
- the meshio 5.3.5 source distribution on PyPI (MIT): its OBJ and PLY test meshes (a Stanford
  bunny range scan among them);
- the sample meshes pymeshlab ships in its wheel (GPL-3.0; read at test time, never copied into
  the repository): OBJ from several exporters, a textured OBJ, coloured PLY, a range map;
- files written here by pymeshlab (MeshLab's writers: PLY binary/ASCII with and without
  colours, STL binary/ASCII, OBJ) and by trimesh (its PLY, STL and OBJ exporters).

DIR/manifest.json lists every file with its source, licence, and for each reference reader
{"faces", "vertices", "bounds", "area"} (trimesh's also "colours" and "uvs": whether it read
per-vertex colours, texture coordinates) or {"error"}. Downloads are pinned by SHA-256.
"""
import hashlib
import json
import os
import re
import shutil
import ssl
import sys
import tarfile
import urllib.request
from pathlib import Path

import numpy as np

SDISTS = [
    # (package, file, sha256, licence, members: path prefix inside the archive)
    (
        "openmesh",
        "openmesh-1.2.1.tar.gz",
        "6fd3fa41a68148e4a7523f562426aa9758bf65ccc6642abcf79c37bae9c6af3c",
        "BSD-3-Clause",
        "openmesh-1.2.1/OpenMesh/src/Unittests/TestFiles/",
    ),
    (
        "meshio",
        "meshio-5.3.5.tar.gz",
        "f21f01abd9f29ba06ea119304b3d39e610421cfe93b9dd23362834919f87586d",
        "MIT",
        "meshio-5.3.5/tests/meshes/",
    ),
]
MESH = (".obj", ".ply", ".stl")
SIDECAR = (".mtl", ".png", ".jpg")


def fetch(package, name, sha256, downloads):
    dest = downloads / name
    if dest.exists() and hashlib.sha256(dest.read_bytes()).hexdigest() == sha256:
        return dest
    index = os.environ.get("PIP_INDEX_URL", "https://pypi.org/simple").rstrip("/")
    cafile = os.environ.get("PIP_CERT") or os.environ.get("SSL_CERT_FILE")
    ctx = ssl.create_default_context(cafile=cafile if cafile and os.path.exists(cafile) else None)
    page = urllib.request.urlopen(f"{index}/{package}/", context=ctx, timeout=120).read().decode()
    links = re.findall(r'href="([^"]*' + re.escape(name) + r'[^"]*)"', page)
    if not links:
        sys.exit(f"reader_corpus: {index}/{package}/ does not list {name}")
    url = urllib.request.urljoin(f"{index}/{package}/", links[0].split("#")[0])
    data = urllib.request.urlopen(url, context=ctx, timeout=300).read()
    got = hashlib.sha256(data).hexdigest()
    if got != sha256:
        sys.exit(f"reader_corpus: {url}: SHA-256 {got}, expected {sha256}")
    downloads.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(".part")
    tmp.write_bytes(data)
    tmp.replace(dest)
    return dest


def extract(archive, prefix, out):
    with tarfile.open(archive) as t:
        for m in t.getmembers():
            if not m.isfile() or not m.name.startswith(prefix):
                continue
            if not m.name.lower().endswith(MESH + SIDECAR):
                continue
            rel = m.name[len(prefix):]
            dest = out / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            with t.extractfile(m) as src, open(dest, "wb") as dst:
                shutil.copyfileobj(src, dst)


def bounds(v):
    v = np.asarray(v, dtype=np.float64)
    return [v.min(axis=0).tolist(), v.max(axis=0).tolist()] if len(v) else None


def read_trimesh(path):
    import trimesh

    try:
        m = trimesh.load(str(path), process=False, force="mesh")
    except Exception as e:  # any failure is the reference's answer
        return {"error": f"{type(e).__name__}: {e}"[:200]}
    faces = len(getattr(m, "faces", []))
    area = float(m.area) if faces else 0.0
    kind = getattr(m, "visual", None) and m.visual.kind
    return {
        "faces": faces,
        "vertices": len(m.vertices),
        "bounds": bounds(m.vertices),
        "area": area,
        "colours": kind == "vertex",
        "uvs": kind == "texture" and getattr(m.visual, "uv", None) is not None,
    }


def read_pymeshlab(path):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except Exception as e:
        return {"error": f"{type(e).__name__}: {e}"[:200]}
    m = ms.current_mesh()
    area = float(ms.get_geometric_measures()["surface_area"]) if m.face_number() else 0.0
    return {
        "faces": m.face_number(),
        "vertices": m.vertex_number(),
        "bounds": bounds(m.vertex_matrix()),
        "area": area,
    }


def write_variants(pml_samples, out):
    """Files written by MeshLab's and trimesh's own writers."""
    import pymeshlab
    import trimesh

    out.mkdir(parents=True, exist_ok=True)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(pml_samples / "colored_airplane.ply"))
    ms.save_current_mesh(str(out / "meshlab-binary-colours.ply"), binary=True)
    ms.save_current_mesh(str(out / "meshlab-ascii-colours.ply"), binary=False)
    ms.save_current_mesh(str(out / "meshlab-binary-plain.ply"), binary=True, save_vertex_color=False)
    ms.save_current_mesh(str(out / "meshlab-binary.STL"), binary=True)
    ms.save_current_mesh(str(out / "meshlab-ascii.stl"), binary=False)
    ms.save_current_mesh(str(out / "meshlab-colours.obj"))
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(pml_samples / "bunny10k_textured.obj"))
    ms.save_current_mesh(str(out / "meshlab-textured.obj"))
    ms.save_current_mesh(str(out / "meshlab-wedge-uv.ply"), binary=True)

    m = trimesh.load(str(pml_samples / "bone.ply"), process=False, force="mesh")
    rgba = np.random.default_rng(3).integers(0, 256, size=(len(m.vertices), 4), dtype=np.uint8)
    rgba[:, 3] = 255
    m.visual.vertex_colors = rgba
    m.export(str(out / "trimesh-binary.ply"), encoding="binary")
    m.export(str(out / "trimesh-ascii.ply"), encoding="ascii")
    m.export(str(out / "trimesh.obj"))
    m.export(str(out / "trimesh-binary.stl"))
    m.export(str(out / "trimesh-ascii.stl"), file_type="stl_ascii")


def main():
    root = Path(sys.argv[1]).resolve()
    files = root / "files"
    if files.exists():
        shutil.rmtree(files)
    sources = []
    for package, name, sha, licence, prefix in SDISTS:
        archive = fetch(package, name, sha, root / "downloads")
        extract(archive, prefix, files / package)
        sources.append((package, f"{name} (PyPI, SHA-256 {sha[:12]}…)", licence))
    import pymeshlab

    samples = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
    shutil.copytree(samples, files / "pymeshlab", ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    sources.append(("pymeshlab", "the pymeshlab wheel (scripts/requirements.txt): tests/sample_meshes", "GPL-3.0"))
    write_variants(samples, files / "written")
    sources.append(("written", "written here by pymeshlab's and trimesh's writers", "—"))
    licences = {s[0]: (s[1], s[2]) for s in sources}
    entries = []
    for p in sorted(files.rglob("*")):
        if not p.is_file() or not p.name.lower().endswith(MESH):
            continue
        rel = p.relative_to(files)
        origin, licence = licences[rel.parts[0]]
        entries.append(
            {
                "file": str(rel),
                "source": origin,
                "licence": licence,
                "trimesh": read_trimesh(p),
                "pymeshlab": read_pymeshlab(p),
            }
        )
    manifest = {"files": entries}
    tmp = root / "manifest.json.part"
    tmp.write_text(json.dumps(manifest, indent=1))
    tmp.replace(root / "manifest.json")
    print(f"reader_corpus: {len(entries)} files in {files}")


if __name__ == "__main__":
    main()
