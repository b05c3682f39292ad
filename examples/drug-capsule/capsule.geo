// A drug-loaded gel capsule: a cylinder of radius 1 mm and length 3 mm with hemispherical ends,
// coated on its whole outer surface.  Its r-z section above the mid-plane, by symmetry
// (x = r, y = z; Gmsh's built-in kernel; lengths in mm).
// Mesh it with:  gmsh capsule.geo -2 -o capsule.msh   (Gmsh 4 writes format 4.1)
R = 1;        // radius
H = 1.5;      // half the cylinder's length
Point(1) = {0, 0, 0};
Point(2) = {R, 0, 0};
Point(3) = {R, H, 0};
Point(4) = {0, H, 0};          // the end's centre
Point(5) = {0, H + R, 0};
Line(1) = {1, 2};              // mid-plane
Line(2) = {2, 3};              // side
Circle(3) = {3, 4, 5};         // end
Line(4) = {5, 1};              // axis
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};

Physical Surface("gel") = {1};
Physical Curve("zsym") = {1};
Physical Curve("side") = {2};
Physical Curve("end") = {3};
Physical Curve("axis") = {4};

// 0.1 mm at the coating, where the drug's boundary layer is, 0.25 mm inside (drug-release's default mesh)
Field[1] = Distance;
Field[1].CurvesList = {2, 3};
Field[2] = Threshold;
Field[2].InField = 1;
Field[2].SizeMin = 0.1;
Field[2].SizeMax = 0.25;
Field[2].DistMin = 0.1;
Field[2].DistMax = 0.5;
Background Field = 2;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.ElementOrder = 2;        // second-order elements: gelsurf curves the ends by their mid-edge nodes
