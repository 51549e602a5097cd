"""Read turfsim's VTK export with VTK's own reader (pip install vtk) and print a JSON
summary: points, lines and arrays of each tube file, polygons of each wall file, and the
entries of the .pvd collection. Exit code 3 when the vtk module is missing (the test then
says so, and fails under CI=true)."""
import json
import os
import sys
import xml.etree.ElementTree as ET

try:
    import vtk  # noqa: F401
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
except ImportError as e:  # pragma: no cover
    print(f"python vtk module not available ({e}); pip install vtk", file=sys.stderr)
    sys.exit(3)

folder = sys.argv[1]
out = {"tubes": [], "walls": [], "pvd": []}
for name in sorted(os.listdir(folder)):
    if not name.endswith(".vtp"):
        continue
    r = vtkXMLPolyDataReader()
    r.SetFileName(os.path.join(folder, name))
    r.Update()
    o = r.GetOutput()
    pd = o.GetPointData()
    entry = {
        "file": name,
        "points": o.GetNumberOfPoints(),
        "lines": o.GetNumberOfLines(),
        "polys": o.GetNumberOfPolys(),
        "arrays": sorted(pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())),
    }
    if o.GetNumberOfPoints() > 0:
        entry["z_range"] = list(o.GetBounds()[4:6])
    if pd.GetArray("stuck") is not None:
        a = pd.GetArray("stuck")
        entry["stuck"] = int(sum(a.GetValue(i) for i in range(a.GetNumberOfTuples())))
    (out["walls"] if name.endswith("-walls.vtp") else out["tubes"]).append(entry)
root = ET.parse(os.path.join(folder, "turf.pvd")).getroot()
out["pvd"] = [d.get("file") for d in root.iter("DataSet")]
print(json.dumps(out))
