"""Motion capture of the two Noitom PN Studio suits: the Axis Studio BVH broadcast datagrams (`pns_datagram`, the
same rules as the device's C++ decoder, docs/pnstudio.md), a decoded frame read through its skeleton
(`pns_frame`), and BVH files of any skeleton with forward kinematics (`bvh`)."""
