"""Render two states of turfsim's VTK export side by side, off screen, with VTK itself
(pip install vtk): tubes as tubes coloured by curvature (1/um), substrate and punch as
translucent planes, seen from the side (z up). The picture in README comes from:

    turfsim scene export STATE.h5 --out vtk
    python3 docs/scripts/render_vtk.py vtk 01-relaxed 13-compress-final docs/figures/vtk_export.png

Arguments: the export folder, the two state names (file stems, without .vtp), the PNG."""
import sys

import vtk
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

folder, left, right, png = sys.argv[1:5]


def read(name):
    r = vtkXMLPolyDataReader()
    r.SetFileName(f"{folder}/{name}.vtp")
    r.Update()
    return r.GetOutput()


lut = vtk.vtkLookupTable()
lut.SetHueRange(0.667, 0.0)
lut.SetTableRange(0.0, 4.0)
lut.Build()


def renderer(state, viewport, title):
    ren = vtk.vtkRenderer()
    ren.SetViewport(*viewport)
    ren.SetBackground(1, 1, 1)
    tubes = read(state)
    tubes.GetPointData().SetActiveScalars("curvature_per_um")
    tf = vtk.vtkTubeFilter()
    tf.SetInputData(tubes)
    tf.SetRadius(0.010)  # the tube's outer radius, 10 nm (D = 20 nm)
    tf.SetNumberOfSides(8)
    m = vtk.vtkPolyDataMapper()
    m.SetInputConnection(tf.GetOutputPort())
    m.SetLookupTable(lut)
    m.SetScalarRange(0.0, 4.0)
    m.SetScalarModeToUsePointData()
    a = vtk.vtkActor()
    a.SetMapper(m)
    ren.AddActor(a)
    walls = read(state + "-walls")
    wm = vtk.vtkPolyDataMapper()
    wm.SetInputData(walls)
    wm.ScalarVisibilityOff()
    wa = vtk.vtkActor()
    wa.SetMapper(wm)
    wa.GetProperty().SetColor(0.5, 0.5, 0.5)
    wa.GetProperty().SetOpacity(0.25)
    ren.AddActor(wa)
    t = vtk.vtkTextActor()
    t.SetInput(title)
    t.GetTextProperty().SetColor(0, 0, 0)
    t.GetTextProperty().SetFontSize(18)
    t.SetPosition(10, 10)
    ren.AddViewProp(t)
    return ren


win = vtk.vtkRenderWindow()
win.SetOffScreenRendering(1)
win.SetSize(1200, 700)
a = renderer(left, (0.0, 0.0, 0.5, 1.0), left)
b = renderer(right, (0.5, 0.0, 1.0, 1.0), right)
for ren in (a, b):
    win.AddRenderer(ren)
# The same side view for both (along +y, z up), framed on the left state's tubes, so the
# two are at the same scale and the compressed turf is visibly shorter.
bounds = read(left).GetBounds()
cx, cy = (bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2
cz = (bounds[4] + bounds[5]) / 2
height = bounds[5] - bounds[4]
for ren in (a, b):
    cam = ren.GetActiveCamera()
    cam.SetFocalPoint(cx, cy, cz)
    cam.SetPosition(cx, cy - 2.2 * height, cz)
    cam.SetViewUp(0, 0, 1)
    cam.SetViewAngle(30)
    ren.ResetCameraClippingRange()
bar = vtk.vtkScalarBarActor()
bar.SetLookupTable(lut)
bar.SetTitle("curvature (1/um)")
bar.SetNumberOfLabels(5)
bar.GetTitleTextProperty().SetColor(0, 0, 0)
bar.GetLabelTextProperty().SetColor(0, 0, 0)
bar.SetWidth(0.08)
bar.SetHeight(0.5)
bar.SetPosition(0.9, 0.25)
b.AddViewProp(bar)
win.Render()
grab = vtk.vtkWindowToImageFilter()
grab.SetInput(win)
grab.Update()
w = vtk.vtkPNGWriter()
w.SetFileName(png)
w.SetInputConnection(grab.GetOutputPort())
w.Write()
print(f"wrote {png}")
