#!/usr/bin/env bash
# Turn a fresh Debian 12 / Ubuntu 22.04+ NUC into the rig's recorder: hisc-capture starts at power-on.
#   hardware/nuc/provision.sh [options]          apply (as root)
#   hardware/nuc/provision.sh --undo [--purge]   take it all back (--purge also deletes /etc/hisc and the captures)
# Options:
#   --root DIR           install into DIR instead of / (staging or tests): files only, no users, no reloads
#   --skip-build         use the executables already in build/bin (default: run scripts/setup first)
#   --wired-iface NAME   the Ethernet port the sensor is on (default: the first en* interface, else eth0)
#   --wifi-iface NAME    the Wi-Fi interface of the hotspot (default: the first wl* interface, else wlan0)
#   --ssid NAME --psk KEY   the hotspot (default: hisc-rig-HOSTNAME and a random 16-character key)
#   --button-vendor ID --button-product ID   USB ids of the one-key keyboard (default: any, see 70-hisc-button.rules)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
say() { printf 'provision: %s\n' "$*"; }
die() { printf 'provision: error: %s\n' "$*" >&2; exit 1; }

root="" undo=0 purge=0 build=1 wired="" wifi="" ssid="" psk="" vendor="" product=""
while (($#)); do
  case $1 in
    --root) root=${2:?--root needs a folder}; shift 2 ;;
    --undo) undo=1; shift ;;
    --purge) purge=1; shift ;;
    --skip-build) build=0; shift ;;
    --wired-iface) wired=${2:?}; shift 2 ;;
    --wifi-iface) wifi=${2:?}; shift 2 ;;
    --ssid) ssid=${2:?}; shift 2 ;;
    --psk) psk=${2:?}; shift 2 ;;
    --button-vendor) vendor=${2:?}; shift 2 ;;
    --button-product) product=${2:?}; shift 2 ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
live=1; [ -z "$root" ] || live=0
[ $live -eq 0 ] || [ "$(id -u)" -eq 0 ] || die "run as root (or stage with --root DIR)"
R=${root%/}
record=$R/var/lib/hisc/provisioned-files   # every file this script installed, for --undo

if ((undo)); then
  [ -f "$record" ] || die "$record: not found: nothing was provisioned here"
  if ((live)); then systemctl disable --now hisc-capture.service || true
  else systemctl --root="$R" disable hisc-capture.service >/dev/null 2>&1 || true; fi
  while read -r f; do rm -f "$R$f"; done < "$record"
  rm -f "$record"
  if ((purge)); then rm -rf "$R/etc/hisc" "$R/var/lib/hisc"; fi
  if ((live)); then
    systemctl daemon-reload; udevadm control --reload || true; sysctl --system >/dev/null || true
    nmcli connection reload 2>/dev/null || true
    ((purge)) && { userdel hisc 2>/dev/null || true; }
  fi
  if ((purge)); then say "undone, rig file and captures deleted"; else say "undone (kept /etc/hisc and the captures)"; fi
  exit 0
fi

if ((build)); then say "building (scripts/setup)"; "$repo/scripts/setup"; fi
for exe in hisc-capture hisc-replay hisc-odom; do
  [ -x "$repo/build/bin/$exe" ] || die "$repo/build/bin/$exe: not built (run scripts/setup)"
done
first_iface() { ls /sys/class/net 2>/dev/null | grep -E "^$1" | head -n1; }
wired=${wired:-$(first_iface en)}; wired=${wired:-eth0}
wifi=${wifi:-$(first_iface wl)}; wifi=${wifi:-wlan0}
ssid=${ssid:-hisc-rig-$(hostname -s)}
psk=${psk:-$(head -c 12 /dev/urandom | base64 | tr -d '/+=' | head -c 16)}
[ ${#psk} -ge 8 ] || die "--psk: WPA2 needs at least 8 characters"
vendor=${vendor:-*} product=${product:-*}

mkdir -p "$R/var/lib/hisc"
installed=()
put() {  # put MODE SOURCE DEST [sed expression]
  local mode=$1 src=$2 dst=$3 expr=${4:-}
  mkdir -p "$(dirname "$R$dst")"
  if [ -n "$expr" ]; then sed -e "$expr" "$src" > "$R$dst"; else cp "$src" "$R$dst"; fi
  chmod "$mode" "$R$dst"
  installed+=("$dst")
}
for exe in hisc-capture hisc-replay hisc-odom; do put 0755 "$repo/build/bin/$exe" "/usr/local/bin/$exe"; done
if [ -d "$repo/device/web" ]; then
  while IFS= read -r -d '' f; do put 0644 "$f" "/usr/local/share/hisc/web/${f#"$repo/device/web/"}"; done \
    < <(find "$repo/device/web" -type f -print0)
fi
put 0644 "$repo/hardware/README.md" /usr/local/share/hisc/README.md
put 0644 "$here/hisc-capture.service" /etc/systemd/system/hisc-capture.service
put 0644 "$here/60-hisc-net.conf" /etc/sysctl.d/60-hisc-net.conf
put 0644 "$here/70-hisc-button.rules" /etc/udev/rules.d/70-hisc-button.rules \
  "s/@VENDOR@/$vendor/; s/@PRODUCT@/$product/"
put 0600 "$here/hisc-ouster.nmconnection" /etc/NetworkManager/system-connections/hisc-ouster.nmconnection \
  "s/@WIRED_IFACE@/$wired/"
put 0600 "$here/hisc-hotspot.nmconnection" /etc/NetworkManager/system-connections/hisc-hotspot.nmconnection \
  "s/@WIFI_IFACE@/$wifi/; s/@SSID@/$ssid/; s/@PSK@/$psk/"

# The rig file is the site's own after the first install: never overwritten, not removed by --undo.
rig=$R/etc/hisc/rig.json
if [ ! -f "$rig" ]; then
  mkdir -p "$(dirname "$rig")"
  token=$(head -c 9 /dev/urandom | base64 | tr -d '/+=' | head -c 10)
  python3 "$here/rig_for_nuc.py" "$repo/common/config/rig.json" "$rig" --token "$token"
  say "wrote $rig (pairing token for the phone: $token)"
fi
printf '%s\n' "${installed[@]}" > "$record"

if ((live)); then
  id hisc >/dev/null 2>&1 || useradd --system --home-dir /var/lib/hisc --shell /usr/sbin/nologin --groups input hisc
  mkdir -p /var/lib/hisc/captures && chown -R hisc:hisc /var/lib/hisc
  sysctl --system >/dev/null
  udevadm control --reload && udevadm trigger --subsystem-match=input
  nmcli connection reload && { nmcli connection up hisc-ouster || say "hisc-ouster not up yet (is the sensor plugged in?)"; }
  systemctl daemon-reload
  systemctl enable --now hisc-capture.service
else
  mkdir -p "$R/var/lib/hisc/captures"
  systemctl --root="$R" enable hisc-capture.service >/dev/null 2>&1
fi
say "installed ${#installed[@]} files into ${R:-/}; hotspot '$ssid' on $wifi (key: $psk), sensor on $wired"
