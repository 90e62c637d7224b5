"""Standard 3DGS .ply (as written by the original gaussian-splatting code and read by its viewers).

Binary little endian, one `vertex` element of float32 properties in this order:
x y z nx ny nz f_dc_0..2 f_rest_0..(3K-1) opacity scale_0..2 rot_0..3, with raw
(pre-activation) values: opacity logit, log-scales, quaternion wxyz unnormalised. The
f_rest block is channel-major: shN (N, K, 3) is stored as (N, 3, K) flattened, so
f_rest_0..K-1 are the red coefficients. The file always holds degree 3 (K = 15, 45 f_rest): the
reference code and viewers built on it (SIBR) read exactly that many, so lower degrees are written
zero-padded, and reading drops the high bands that are zero for every Gaussian. Normals are zeros.
Written and read with numpy structured arrays; Open3D and trimesh open the file as a point
cloud. The fit's eps2d (`SplatFitConfig.eps2d`, 0.01 px^2) is not stored: viewers add their own
(often 0.3 px^2), which renders the Gaussians slightly softer than they were fitted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

_HEADER_END = b"end_header\n"
FILE_SH_COEFFICIENTS = 15  # degree 3, less the DC term


def _property_names(num_rest: int) -> list[str]:
    return (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
            + [f"f_rest_{i}" for i in range(num_rest)]
            + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])


def _numpy(value) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=np.float32)


def params_to_arrays(params) -> dict[str, np.ndarray]:
    """float32 numpy copies of the raw parameters (means, scales, quats, opacities, sh0, shN)."""
    arrays = {key: _numpy(params[key]) for key in ("means", "scales", "quats", "opacities", "sh0")}
    n = len(arrays["means"])
    arrays["opacities"] = arrays["opacities"].reshape(n)
    arrays["sh0"] = arrays["sh0"].reshape(n, 1, 3)
    arrays["shN"] = _numpy(params["shN"]).reshape(n, -1, 3) if "shN" in params else np.zeros((n, 0, 3), np.float32)
    return arrays


def save_ply(params, path) -> Path:
    """Write `params` (ParameterDict or dict of tensors/arrays) as a 3DGS .ply; returns the path."""
    arrays = params_to_arrays(params)
    n, k = len(arrays["means"]), FILE_SH_COEFFICIENTS
    if arrays["shN"].shape[1] > k:
        raise ValueError(f"{path}: the 3DGS layout holds SH degree 3 at most, got {arrays['shN'].shape[1]} "
                         f"higher coefficients")
    arrays["shN"] = np.pad(arrays["shN"], ((0, 0), (0, k - arrays["shN"].shape[1]), (0, 0)))
    names = _property_names(3 * k)
    columns = np.concatenate([
        arrays["means"],
        np.zeros((n, 3), np.float32),
        arrays["sh0"].reshape(n, 3),
        arrays["shN"].transpose(0, 2, 1).reshape(n, 3 * k),
        arrays["opacities"][:, None],
        arrays["scales"],
        arrays["quats"],
    ], axis=1).astype("<f4")
    if not np.isfinite(columns).all():
        raise ValueError(f"{path}: refusing to write non-finite Gaussian parameters")
    records = np.empty(n, dtype=[(name, "<f4") for name in names])
    for index, name in enumerate(names):
        records[name] = columns[:, index]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property float {name}" for name in names]
    header += ["end_header"]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        handle.write(records.tobytes())
    return path


_PLY_TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1", "uint8": "u1",
              "char": "i1", "int8": "i1", "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
              "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4"}


def load_ply(path, as_tensors: bool = False, device="cpu"):
    """Read a 3DGS .ply (binary, little or big endian) into raw arrays keyed like `params`.

    Returns numpy float32 arrays, or an `nn.ParameterDict` when `as_tensors`.
    """
    data = Path(path).read_bytes()
    end = data.find(_HEADER_END)
    if not data.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    lines = data[:end].decode("ascii").splitlines()
    endian, count, fields, in_vertex = "<", None, [], False
    for line in lines[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            if parts[1] == "ascii":
                raise ValueError(f"{path}: ASCII PLY is not supported")
            endian = "<" if parts[1] == "binary_little_endian" else ">"
        elif parts[0] == "element":
            in_vertex = parts[1] == "vertex"
            if in_vertex:
                count = int(parts[2])
            elif count is None:
                raise ValueError(f"{path}: elements before 'vertex' are not supported")
        elif parts[0] == "property" and in_vertex:
            if parts[1] == "list":
                raise ValueError(f"{path}: list properties in 'vertex' are not supported")
            fields.append((parts[2], endian + _PLY_TYPES[parts[1]]))
    if count is None:
        raise ValueError(f"{path}: no vertex element")
    records = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end + len(_HEADER_END))
    names = {name for name, _ in fields}

    def stack(keys):
        missing = [key for key in keys if key not in names]
        if missing:
            raise ValueError(f"{path}: missing properties {missing}")
        return np.stack([records[key].astype(np.float32) for key in keys], axis=1) if keys \
            else np.zeros((count, 0), np.float32)

    num_rest = sum(1 for name in names if name.startswith("f_rest_"))
    k = num_rest // 3
    degree = round(np.sqrt(k + 1)) - 1
    if num_rest % 3 or (degree + 1) ** 2 - 1 != k:
        raise ValueError(f"{path}: {num_rest} f_rest properties is not 3 x ((degree + 1)^2 - 1)")
    arrays = {
        "means": stack(["x", "y", "z"]),
        "scales": stack(["scale_0", "scale_1", "scale_2"]),
        "quats": stack(["rot_0", "rot_1", "rot_2", "rot_3"]),
        "opacities": stack(["opacity"]).reshape(count),
        "sh0": stack(["f_dc_0", "f_dc_1", "f_dc_2"]).reshape(count, 1, 3),
        "shN": stack([f"f_rest_{i}" for i in range(num_rest)]).reshape(count, 3, k).transpose(0, 2, 1).copy(),
    }
    while degree > 0 and not arrays["shN"][:, degree ** 2 - 1:].any():  # zero-padded bands
        degree -= 1
    arrays["shN"] = arrays["shN"][:, :(degree + 1) ** 2 - 1].copy()
    if not as_tensors:
        return arrays
    return torch.nn.ParameterDict({key: torch.nn.Parameter(torch.as_tensor(value, device=device))
                                   for key, value in arrays.items()})
