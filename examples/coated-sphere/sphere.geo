// A gel ball of radius 1 mm, its octant by symmetry (Gmsh, OpenCASCADE kernel; lengths in mm).
// Mesh it with:  gmsh sphere.geo -3 -o sphere.msh   (Gmsh 4 writes format 4.1)
SetFactory("OpenCASCADE");
R = 1;
Sphere(1) = {0, 0, 0, R};
Box(2) = {0, 0, 0, 2 * R, 2 * R, 2 * R};
BooleanIntersection(3) = { Volume{1}; Delete; }{ Volume{2}; Delete; };

e = 1e-6;
xsym[] = Surface In BoundingBox{-e, -e, -e, e, R + e, R + e};
ysym[] = Surface In BoundingBox{-e, -e, -e, R + e, e, R + e};
zsym[] = Surface In BoundingBox{-e, -e, -e, R + e, R + e, e};
surface[] = Boundary{ Volume{3}; };
surface[] -= {xsym[], ysym[], zsym[]};

Physical Volume("gel") = {3};
Physical Surface("xsym") = {xsym[]};
Physical Surface("ysym") = {ysym[]};
Physical Surface("zsym") = {zsym[]};
Physical Surface("surface") = {surface[]};

Mesh.MeshSizeMax = 0.2;
Mesh.ElementOrder = 2;        // second-order elements: gelsurf curves the ball by their mid-edge nodes
