// Helmet bracket for the Ouster OS1-128, parametric (OpenSCAD, units mm).
// Frame: x = the wearer's right, y = forward, z = up; origin at the SMPL head joint of the wearer.
// The bracket sits on the helmet's crown, lifts the sensor and tilts its spin axis forward by tilt_down_deg,
// so that the 45 deg vertical field of view covers the ground ahead and the second person.
// hardware/tools/export_bracket renders it to STL and reads the mount it implies from the MOUNT echo below.

tilt_down_deg = 45;            // tilt of the spin axis towards the front
helmet_top_above_head_joint = 178; // SMPL head joint to the helmet crown: 153 mm of head (open body model) + 25 mm shell
helmet_radius = 110;           // crown curvature the saddle is cut to
base_size = [70, 90];          // footprint on the crown (x, y)
base_thickness = 6;
strap_slot = [28, 4];          // slots for the two helmet straps
riser_height = 30.34;          // from the base's top to the tilt pivot
riser_forward = 24.34;         // pivot ahead of the head joint
plate_thickness = 8;           // the plate the sensor's base is bolted to
plate_diameter = 90;           // OS1 base is 87 mm across
sensor_bolt_circle = 60;       // check against your sensor's mechanical drawing before printing
sensor_bolt_d = 4.5;           // M4 clearance
cable_exit = [18, 30];         // opening for the sensor's cable, towards the back
$fn = 72;

crown_z = helmet_top_above_head_joint;
pivot = [0, riser_forward, crown_z + base_thickness + riser_height];

// The sensor frame's origin is the centre of the sensor's base, on the plate's top face.
function tilt_matrix(a) = [[1, 0, 0], [0, cos(a), -sin(a)], [0, sin(a), cos(a)]];  // as rotate([a, 0, 0])
sensor_origin = pivot + tilt_matrix(-tilt_down_deg) * [0, 0, plate_thickness];
echo(str("MOUNT {\"above_head_joint_mm\": ", sensor_origin[2], ", \"forward_of_head_joint_mm\": ",
         sensor_origin[1], ", \"left_of_head_joint_mm\": ", -sensor_origin[0],
         ", \"tilt_down_deg\": ", tilt_down_deg, "}"));

module base() {
  difference() {
    translate([-base_size[0] / 2, riser_forward - base_size[1] / 2, crown_z - 4])
      cube([base_size[0], base_size[1], base_thickness + 4]);
    // Saddle: the underside follows the crown.
    translate([0, 0, crown_z - helmet_radius]) sphere(r = helmet_radius, $fn = 120);
    for (y = [-1, 1])
      translate([-strap_slot[0] / 2, riser_forward + y * 30 - strap_slot[1] / 2, crown_z - 10])
        cube([strap_slot[0], strap_slot[1], 30]);
  }
}

module riser() {
  hull() {
    translate([0, riser_forward, crown_z + base_thickness - 0.01]) cylinder(d = 50, h = 0.01);
    translate(pivot) rotate([-tilt_down_deg, 0, 0]) cylinder(d = plate_diameter * 0.6, h = 0.01);
  }
}

module plate() {
  translate(pivot) rotate([-tilt_down_deg, 0, 0]) difference() {
    cylinder(d = plate_diameter, h = plate_thickness);
    for (a = [45 : 90 : 315])
      rotate([0, 0, a]) translate([sensor_bolt_circle / 2, 0, -1]) cylinder(d = sensor_bolt_d, h = plate_thickness + 2);
    translate([-cable_exit[0] / 2, -plate_diameter / 2 - 1, -1]) cube([cable_exit[0], cable_exit[1], plate_thickness + 2]);
  }
}

union() { base(); riser(); plate(); }
