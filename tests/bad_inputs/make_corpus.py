#!/usr/bin/env python3
"""Writes the bad-input corpus: one small file per way an input can be wrong, and
cases.json (the command, and words the error message must contain). Run once; the
files are committed, so the suite never depends on this script's output changing.
Usage: tests/bad_inputs/make_corpus.py   (writes next to itself)"""
import gzip, json, os, struct

here = os.path.dirname(os.path.abspath(__file__))
files = os.path.join(here, "files")
os.makedirs(files, exist_ok=True)
cases = []

def put(name, data):
    with open(os.path.join(files, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

def case(name, data, expect, command="convert", out=".vdb", extra="", names=None):
    """names: the file the message must name (default: this one)."""
    put(name, data)
    cases.append({"file": name, "command": command, "output": out, "args": extra, "expect": expect, "names": name if names is None else names})

# ---- scenes: every key wrong in type, range or name ------------------------------
SPH = '{"sphere": {"radius": 1}}'
def obj(extra="", source=SPH):
    return '{"objects": [{"name": "a", "source": %s%s}]}' % (source, extra)
scene_cases = [
    ("radius_negative", obj(source='{"sphere": {"radius": -1}}'), "/objects/0/source/sphere/radius"),
    ("radius_zero", obj(source='{"sphere": {"radius": 0}}'), "> 0"),
    ("radius_string", obj(source='{"sphere": {"radius": "big"}}'), "expected a number"),
    ("radius_missing", obj(source='{"sphere": {}}'), 'sphere needs "radius"'),
    ("sphere_unknown_key", obj(source='{"sphere": {"radius": 1, "raduis": 2}}'), "raduis"),
    ("center_two", obj(source='{"sphere": {"radius": 1, "center": [0, 0]}}'), "expected an array of 3 numbers"),
    ("center_huge", obj(source='{"sphere": {"radius": 1, "center": [1e301, 0, 0]}}'), "out of range"),
    ("torus_minor_big", obj(source='{"torus": {"major_radius": 1, "minor_radius": 2}}'), "minor_radius must be smaller"),
    ("torus_axis_zero", obj(source='{"torus": {"major_radius": 2, "minor_radius": 1, "axis": [0, 0, 0]}}'), "non-zero vector"),
    ("torus_no_radii", obj(source='{"torus": {"major_radius": 2}}'), "torus needs"),
    ("box_size_negative", obj(source='{"box": {"size": [1, -1, 1]}}'), "size"),
    ("box_size_missing", obj(source='{"box": {}}'), 'box needs "size"'),
    ("box_rotation_huge", obj(source='{"box": {"size": 1, "rotation_deg": [1e7, 0, 0]}}'), "rotation_deg"),
    ("tetra_edge_missing", obj(source='{"tetrahedron": {}}'), 'tetrahedron needs "edge"'),
    ("two_sources", obj(source='{"sphere": {"radius": 1}, "box": {"size": 1}}'), "exactly one"),
    ("source_unknown", obj(source='{"cone": {"radius": 1}}'), "cone"),
    ("mesh_no_path", obj(source='{"mesh": {}}'), 'mesh needs "path"'),
    ("mesh_missing_file", obj(source='{"mesh": {"path": "nothere.obj"}}'), "no such file"),
    ("mesh_sign_bad", obj(source='{"mesh": {"path": "x.obj", "sign": "magic"}}'), '"magic" is not valid'),
    ("mesh_engine_bad", obj(source='{"mesh": {"path": "x.obj", "engine": "fast"}}'), '"fast" is not valid'),
    ("mask_two_selectors", obj(source='{"mask": {"path": "m.nii", "label": 1, "threshold": 2}}'), "at most one of label"),
    ("mask_label_negative", obj(source='{"mask": {"path": "m.nii", "label": -1}}'), "out of range"),
    ("mask_labels_empty", obj(source='{"mask": {"path": "m.nii", "labels": []}}'), 'expected "all" or an array'),
    ("mask_method_bad", obj(source='{"mask": {"path": "m.nii", "method": "magic"}}'), '"magic" is not valid'),
    ("mask_iterations_float", obj(source='{"mask": {"path": "m.nii", "iterations": 1.5}}'), "expected an integer"),
    ("mask_reference_mesh", obj(source='{"mask": {"path": "m.nii", "reference": {"mesh": {"path": "a.obj"}}}}'), "a reference is an analytic shape"),
    ("vdb_no_path", obj(source='{"vdb": {"grid": "a"}}'), 'vdb needs "path"'),
    ("voxel_size_zero", obj(', "voxel_size": 0'), "voxel_size"),
    ("half_width_small", obj(', "half_width": 0.1'), "[0.5, 256]"),
    ("encoding_bad", obj(', "encoding": "fp4"'), "fp4"),
    ("normals_gaussian_8", obj(', "normals": {"gaussian": 8}'), "7, 13 or 19"),
    ("normals_bad", obj(', "normals": "smooth"'), "smooth"),
    ("material_opacity_zero", obj(', "material": {"opacity": 0}'), "opacity"),
    ("material_color_big", obj(', "material": {"color": [2, 0, 0]}'), "out of range"),
    ("material_unknown", obj(', "material": {"glossy": 1}'), "glossy"),
    ("name_fog", '{"objects": [{"name": "density", "source": %s}]}' % SPH, "fog"),
    ("name_twice", '{"objects": [{"name": "a", "source": %s}, {"name": "a", "source": %s}]}' % (SPH, SPH), "used twice"),
    ("objects_not_array", '{"objects": {"a": 1}}', "expected an array of objects"),
    ("objects_empty", '{"objects": []}', "no objects"),
    ("top_unknown", '{"objects": [], "cameras": {}}', 'unknown key "cameras"'),
    ("camera_fov_200", obj()[:-1] + ', "camera": {"fov": 200}}', "(0, 179]"),
    ("camera_eye_string", obj()[:-1] + ', "camera": {"eye": "here"}}', "expected an array of 3 numbers"),
    ("camera_width_zero", obj()[:-1] + ', "camera": {"projection": "orthographic", "width": 0}}', "width"),
    ("camera_projection_bad", obj()[:-1] + ', "camera": {"projection": "fisheye"}}', "fisheye"),
    ("lights_not_array", obj()[:-1] + ', "lights": {"direction": [0, 0, 1]}}', "expected an array of lights"),
    ("light_direction_zero", obj()[:-1] + ', "lights": [{"direction": [0, 0, 0]}]}', "non-zero vector"),
    ("lights_17", obj()[:-1] + ', "lights": [%s]}' % ", ".join(['{"direction": [0, 0, 1]}'] * 17), "at most 16 lights"),
    ("image_width_zero", obj()[:-1] + ', "image": {"width": 0}}', "out of range"),
    ("image_height_huge", obj()[:-1] + ', "image": {"height": 100000}}', "out of range"),
    ("image_samples_zero", obj()[:-1] + ', "image": {"samples": 0}}', "out of range"),
    ("image_background_3", obj()[:-1] + ', "image": {"background": [0, 0, 0]}}', "expected 4 numbers"),
    ("frames_bad", obj()[:-1] + ', "frames": {"start": 5, "end": 1}}', "frames"),
    ("json_trailing_comma", '{"objects": [,]}', "not valid JSON"),
    ("json_nan", obj(source='{"sphere": {"radius": NaN}}'), "not valid JSON"),
    ("json_number_overflow", obj(source='{"sphere": {"radius": 1e999}}'), "out of range"),
    ("json_truncated", '{"objects": [{"name": "a", "source": {"sph', "not valid JSON"),
    ("json_empty", "", "not valid JSON"),
    ("json_nested_deep", "[" * 100000 + "]" * 100000, "nested deeper than 32 levels"),
    ("json_top_array", "[1, 2, 3]", "expected an object"),
]
for name, text, expect in scene_cases:
    case("scene_%s.json" % name, text, expect, names="nothere.obj" if name == "mesh_missing_file" else None)
put("scene_bad_utf8.json", b'{"objects": [{"name": "\xff\xfe", "source": {"sphere": {"radius": 1}}}]}')
cases.append({"file": "scene_bad_utf8.json", "command": "convert", "output": ".vdb", "args": "", "expect": "not valid JSON",
              "names": "scene_bad_utf8.json"})

# ---- meshes -------------------------------------------------------------------
TET_V = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
case("mesh_face_index.obj", TET_V + "f 1 2 9\n", "face")
case("mesh_face_zero.obj", TET_V + "f 0 1 2\n", "face")
case("mesh_nan_vertex.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite")
case("mesh_huge_vertex.obj", "v 0 0 1e308\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "1e+308")
case("mesh_no_faces.obj", TET_V, "contains no faces")
case("mesh_garbage.obj", "this is not a mesh\n\x00\x01\x02", "mesh_garbage.obj")
case("mesh_empty.obj", "", "mesh_empty.obj")
case("mesh_bad_header.ply", "ply\nformat ascii 1.0\nelement vertex three\nend_header\n", "mesh_bad_header.ply")
case("mesh_count_beyond.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
     "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + "\x00" * 24, "mesh_count_beyond.ply")
case("mesh_truncated.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
     "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n", "mesh_truncated.ply")
case("mesh_no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "mesh_no_end_header.ply")
stl_hdr = b"\0" * 80
case("mesh_truncated.stl", stl_hdr + struct.pack("<I", 1000) + b"\0" * 100, "mesh_truncated.stl")
case("mesh_nan.stl", stl_hdr + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, float("nan"), 0, 0, 1, 0, 0, 0, 1, 0, 0),
     "non-finite")
case("mesh_inf_ascii.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex inf 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n",
     "non-finite")
case("mesh_empty.stl", stl_hdr + struct.pack("<I", 0), "contains no faces")
case("mesh_bad_counts.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n", "mesh_bad_counts.off")
case("mesh_face_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "face")
case("mesh_garbage.om", "\x00garbage not an OpenMesh file", "mesh_garbage.om")
case("mesh_not_gzip.obj.gz", TET_V, "mesh_not_gzip.obj.gz")
put("mesh_truncated.obj.gz", gzip.compress((TET_V + "f 1 2 3\n" * 2000).encode())[:60])
cases.append({"file": "mesh_truncated.obj.gz", "command": "convert", "output": ".vdb", "args": "", "expect": "mesh_truncated.obj.gz",
              "names": "mesh_truncated.obj.gz"})

# ---- masks ----------------------------------------------------------------------
def nifti(dims=(4, 4, 4), pixdim=(1, 1, 1), datatype=2, bitpix=8, data=None, sform=None, vox_offset=352.0):
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into("<h", h, 70, datatype)
    struct.pack_into("<h", h, 72, bitpix)
    struct.pack_into("<8f", h, 76, 1, pixdim[0], pixdim[1], pixdim[2], 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, vox_offset)
    if sform is not None:
        struct.pack_into("<h", h, 254, 1)
        struct.pack_into("<12f", h, 280, *sform)
    h[344:348] = b"n+1\0"
    n = dims[0] * dims[1] * dims[2] * bitpix // 8
    body = bytes(data if data is not None else bytes([1]) * n)
    return bytes(h) + b"\0" * 4 + body
case("mask_truncated.nii", nifti()[:352 + 20], "mask_truncated.nii")
put("mask_truncated.nii.gz", gzip.compress(nifti(dims=(16, 16, 16), data=bytes(range(256)) * 16))[:200])
cases.append({"file": "mask_truncated.nii.gz", "command": "convert", "output": ".vdb", "args": "", "expect": "mask_truncated.nii.gz",
              "names": "mask_truncated.nii.gz"})
case("mask_dims_zero.nii", nifti(dims=(0, 4, 4)), "mask_dims_zero.nii")
case("mask_pixdim_tiny.nii", nifti(pixdim=(1e-30, 1, 1)), "mask_pixdim_tiny.nii")
case("mask_pixdim_negative.nii", nifti(pixdim=(1, -3, 1)), "mask_pixdim_negative.nii")
case("mask_sform_nan.nii", nifti(sform=[float("nan")] * 12), "mask_sform_nan.nii")
case("mask_datatype_bad.nii", nifti(datatype=999, bitpix=8), "mask_datatype_bad.nii")
case("mask_empty.nii", nifti(data=bytes(64)), "the mask is empty")
case("mask_header_garbage.nii", b"\x00" * 400, "mask_header_garbage.nii")
NRRD = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n"
case("mask_no_sizes.nrrd", "NRRD0004\ntype: uint8\ndimension: 3\nencoding: raw\n\n" + "\x01" * 64, "mask_no_sizes.nrrd")
case("mask_type_bad.nrrd", NRRD.replace("uint8", "complex") + "\n" + "\x01" * 64, "mask_type_bad.nrrd")
case("mask_encoding_bad.nrrd", NRRD.replace("raw", "bzip2") + "\n" + "\x01" * 64, "mask_encoding_bad.nrrd")
case("mask_short_data.nrrd", NRRD + "\n" + "\x01" * 10, "mask_short_data.nrrd")
case("mask_dimension_2.nrrd", "NRRD0004\ntype: uint8\ndimension: 2\nsizes: 4 4\nencoding: raw\n\n" + "\x01" * 16, "mask_dimension_2.nrrd")
case("mask_spacing_huge.nrrd", NRRD + "spacings: 1 1 1e5\n\n" + "\x01" * 64, "mask_spacing_huge.nrrd")
case("mask_spacing_negative.nrrd", NRRD + "spacings: 1 -2 1\n\n" + "\x01" * 64, "spacings[1] is -2")
case("mask_missing_data.nhdr", NRRD + "data file: nothere.raw\n", "no such file", names="nothere.raw")
case("mask_devzero.nhdr", NRRD + "data file: /dev/zero\n", "mask_devzero.nhdr")
case("mask_list.nhdr", NRRD + "data file: LIST\n", "LIST")
case("mask_not_nrrd.nrrd", "hello\n", "mask_not_nrrd.nrrd")
case("mask_short.raw", "\x01" * 10, "mask_short.raw", extra="--dims 4,4,4")
case("mask_no_dims.raw", "\x01" * 64, "--dims", names="")
case("mask_dims_huge.raw", "\x01" * 64, "mask_dims_huge.raw", extra="--dims 1000000,1000000,1000000")

# ---- grid files -------------------------------------------------------------------
case("grid_garbage.vdb", "not a vdb file at all", "grid_garbage.vdb", command="render", out=".exr")
case("grid_empty.vdb", "", "grid_empty.vdb", command="render", out=".exr")
case("grid_magic_only.vdb", struct.pack("<q", 0x56444220), "grid_magic_only.vdb", command="render", out=".exr")
case("grid_garbage.nvdb", "not a nanovdb file", "grid_garbage.nvdb", command="render", out=".exr")
case("grid_empty.nvdb", "", "grid_empty.nvdb", command="render", out=".exr")
case("grid_info_garbage.vdb", "\x20BDV" + "\x00" * 100, "grid_info_garbage.vdb", command="info", out="")
case("grid_convert_garbage.vdb", "xx", "grid_convert_garbage.vdb", command="convert", out=".nvdb")

with open(os.path.join(here, "cases.json"), "w") as f:
    json.dump(cases, f, indent=1)
    f.write("\n")
print("%d cases" % len(cases))
