"""The files ``kdf design`` writes: the front as JSON and CSV, and the project file with the
chosen design (the user's file with its ``kdf`` section replaced, its data paths made
absolute, ``device.fitted: kdf`` and the designed table)."""
import csv
import io
import os
from pathlib import Path

import yaml

from kdf_sim.common.config import load_config
from kdf_sim.common.outputs import dumps, write_file

HEADER = ('# kdf project written by `kdf design`: the KDF sized for this engine (the chosen '
          'point of\n# the front in front.json), with its lookup table. Check it with '
          '`kdf project check`.\n')


def write_front(front, json_path, csv_path):
    """front.json (the rows, the chosen index, the engine's own residual) and front.csv."""
    from kdf_control.scheduling.sizing import front_rows
    rows = front_rows(front)
    document = {'chosen': front.chosen, 'evaluations': front.evaluations,
                'seconds': front.seconds, 'engine_residual_nm': front.engine_residual,
                'units': {'residual': 'N m', 'added_inertia': 'kg m^2', 'max_rod_force': 'N',
                          'max_drive_torque': 'N m', 'lengths': 'm'},
                'rows': rows}
    write_file(json_path, lambda stream: stream.write(dumps(document) + '\n'))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_file(csv_path, lambda stream: stream.write(text.getvalue()))


def _absolute(node, folder):
    """``node`` with every relative ``file`` path made absolute against ``folder``."""
    if isinstance(node, dict):
        return {k: (str((folder / v).resolve()) if k == 'file' and isinstance(v, str)
                    and not os.path.isabs(v) else _absolute(v, folder)) for k, v in node.items()}
    if isinstance(node, list):
        return [_absolute(v, folder) for v in node]
    return node


def designed_project(project, design, table_name, path):
    """Writes the project file of ``design`` (its table ``table_name`` beside it) to ``path``."""
    data = _absolute(load_config(str(Path(project.source))) if Path(project.source).is_file()
                     else {}, project.folder)
    g, m = design.geometry, design.masses
    kdf = dict(data.get('kdf') or {})
    kdf.update(geometry={k: float(getattr(g, k)) for k in ('r_cg', 'r_pg', 'crank_radius',
                                                           'rod_length')} | {'branch': g.branch},
               masses={k: float(getattr(m, k)) for k in m.__dataclass_fields__},
               eccentricity_max=float(design.eccentricity_max))
    data.update(name=design.engine, kdf=kdf, table=table_name)
    data['device'] = {**(data.get('device') or {}), 'fitted': 'kdf'}

    def write(stream):
        stream.write(HEADER)
        yaml.safe_dump(data, stream, sort_keys=False, default_flow_style=None, width=100)
    write_file(path, write)
