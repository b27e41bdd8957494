"""DDS security (SROS2) with the installed wheels: a keystore in the sros2 layout is made with
``openssl`` (the sros2 CLI is not installed), and nodes are started with ``ROS_SECURITY_ENABLE``,
``ROS_SECURITY_STRATEGY=Enforce`` and an enclave each (``--ros-args --enclave``).

The PyPI Fast DDS (ros-fastrtps 2.14) is built without the security plugins: node creation is
then refused ("doesn't have the security libraries"), i.e. the stack fails closed instead of
talking unsecured. If a later wheel has them, the second test checks a secured run: two enclaves
talk under Enforce and a third participant without certificates hears nothing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

LIB = Path(sys.prefix) / "lib"
NO_PLUGINS = "doesn't have the security libraries"
GOVERNANCE = """<?xml version="1.0" encoding="UTF-8"?>
<dds><domain_access_rules><domain_rule>
  <domains><id_range><min>0</min><max>232</max></id_range></domains>
  <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
  <enable_join_access_control>true</enable_join_access_control>
  <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
  <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
  <rtps_protection_kind>SIGN</rtps_protection_kind>
  <topic_access_rules><topic_rule><topic_expression>*</topic_expression>
    <enable_discovery_protection>true</enable_discovery_protection>
    <enable_liveliness_protection>true</enable_liveliness_protection>
    <enable_read_access_control>true</enable_read_access_control>
    <enable_write_access_control>true</enable_write_access_control>
    <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
    <data_protection_kind>ENCRYPT</data_protection_kind>
  </topic_rule></topic_access_rules>
</domain_rule></domain_access_rules></dds>
"""
PERMISSIONS = """<?xml version="1.0" encoding="UTF-8"?>
<dds><permissions><grant name="{name}"><subject_name>CN={name}</subject_name>
  <validity><not_before>2020-01-01T00:00:00</not_before>
            <not_after>2040-01-01T00:00:00</not_after></validity>
  <allow_rule><domains><id_range><min>0</min><max>232</max></id_range></domains>
    <publish><topics><topic>*</topic></topics></publish>
    <subscribe><topics><topic>*</topic></topics></subscribe></allow_rule>
  <default>DENY</default></grant></permissions></dds>
"""
NODE = textwrap.dedent(
    """
    import sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init(args=sys.argv)
    role, seconds = sys.argv[1], float(sys.argv[2])
    n = rclpy.create_node(role)
    got = []
    if role == "talker":
        pub = n.create_publisher(String, "/chatter", 10)
    else:
        n.create_subscription(String, "/chatter", lambda m: got.append(m.data), 10)
    end = time.time() + seconds
    while time.time() < end:
        if role == "talker":
            pub.publish(String(data="secret"))
        rclpy.spin_once(n, timeout_sec=0.1)
    print(role, "received", len(got), flush=True)
    """
)


def openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


def make_keystore(root: Path, enclaves) -> Path:
    """A keystore in the sros2 layout (public/, private/, enclaves/<name>/...), one CA."""
    for d in ("public", "private", "enclaves"):
        (root / d).mkdir(parents=True)
    openssl("ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", "private/ca.key.pem",
            cwd=root)  # fmt: skip
    openssl("req", "-x509", "-new", "-key", "private/ca.key.pem", "-out", "public/ca.cert.pem",
            "-days", "30", "-subj", "/CN=aeroelastic_ros test CA", cwd=root)  # fmt: skip
    for name in ("identity_ca", "permissions_ca"):
        shutil.copy(root / "public/ca.cert.pem", root / f"public/{name}.cert.pem")
    (root / "enclaves/governance.xml").write_text(GOVERNANCE)
    sign = ["smime", "-sign", "-text", "-signer", "public/ca.cert.pem", "-inkey",
            "private/ca.key.pem"]  # fmt: skip
    openssl(*sign, "-in", "enclaves/governance.xml", "-out", "enclaves/governance.p7s", cwd=root)
    for enclave in enclaves:
        e = f"enclaves/{enclave.strip('/')}"
        (root / e).mkdir(parents=True)
        openssl("ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", f"{e}/key.pem",
                cwd=root)  # fmt: skip
        openssl("req", "-new", "-key", f"{e}/key.pem", "-out", f"{e}/req.csr", "-subj",
                f"/CN=\\{enclave}", cwd=root)  # fmt: skip
        openssl("x509", "-req", "-in", f"{e}/req.csr", "-CA", "public/ca.cert.pem", "-CAkey",
                "private/ca.key.pem", "-CAcreateserial", "-out", f"{e}/cert.pem", "-days", "30",
                cwd=root)  # fmt: skip
        (root / e / "permissions.xml").write_text(PERMISSIONS.format(name=enclave))
        openssl(*sign, "-in", f"{e}/permissions.xml", "-out", f"{e}/permissions.p7s", cwd=root)
        for f in ("public/identity_ca.cert.pem", "public/permissions_ca.cert.pem",
                  "enclaves/governance.p7s"):  # fmt: skip
            shutil.copy(root / f, root / e)
    return root


def start(role, seconds, env, enclave=None):
    args = [sys.executable, "-c", NODE, role, str(seconds)]
    if enclave:
        args += ["--ros-args", "--enclave", enclave]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip


@pytest.fixture
def keystore(tmp_path):
    if not shutil.which("openssl"):
        pytest.skip("openssl is not installed")
    return make_keystore(tmp_path / "keystore", ["/talker", "/listener"])


def secure_env(ros_env, keystore):
    return dict(ros_env, ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce",
                ROS_SECURITY_KEYSTORE=str(keystore))  # fmt: skip


def plugins_available(ros_env, keystore) -> tuple[bool, str]:
    p = start("talker", 0.5, secure_env(ros_env, keystore), "/talker")
    out, err = p.communicate(timeout=60)
    return NO_PLUGINS not in err, err


def test_fast_dds_wheel_has_no_security_plugins_and_fails_closed(keystore, ros_env):
    """Evidence: no ``rtps::security`` symbols in libfastrtps, and Enforce refuses to start."""
    libs = sorted(LIB.glob("libfastrtps.so.*"))
    assert libs, "libfastrtps not found in the venv"
    nm = subprocess.run(["nm", "-D", "-C", "--defined-only", str(libs[-1])], capture_output=True,
                        text=True)  # fmt: skip
    if nm.returncode == 0:
        secured = "eprosima::fastrtps::rtps::security" in nm.stdout
    else:  # no binutils: the library's strings tell the same
        secured = b"builtin.PKI-DH" in libs[-1].read_bytes()
    available, err = plugins_available(ros_env, keystore)
    if secured or available:
        pytest.skip("this Fast DDS has the security plugins: see the secured-run test")
    assert NO_PLUGINS in err and "-DSECURITY=ON" in err, err[-1500:]
    # a missing enclave is refused too (rcl checks the keystore before the middleware)
    p = start("talker", 0.5, secure_env(ros_env, keystore), "/nobody")
    _, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "enclaves/nobody' does not exist" in err, err[-1500:]


def test_secured_run_enclaves_talk_and_an_uncertified_node_cannot(keystore, ros_env):
    available, err = plugins_available(ros_env, keystore)
    if not available:
        pytest.skip(f"Fast DDS of the installed wheel has no security plugins ({NO_PLUGINS})")
    env = secure_env(ros_env, keystore)
    talker = start("talker", 12, env, "/talker")
    listener = start("listener", 10, env, "/listener")
    plain = start("listener", 10, {k: v for k, v in ros_env.items() if "SECURITY" not in k})
    outs = {n: p.communicate(timeout=60) for n, p in
            (("talker", talker), ("listener", listener), ("plain", plain))}  # fmt: skip
    assert int(outs["listener"][0].split()[-1]) > 0, outs["listener"]
    assert int(outs["plain"][0].split()[-1]) == 0, outs["plain"]


def test_keystore_layout_is_sros2s(keystore):
    for f in (
        "public/ca.cert.pem",
        "private/ca.key.pem",
        "enclaves/governance.p7s",
        "enclaves/talker/cert.pem",
        "enclaves/talker/key.pem",
        "enclaves/talker/permissions.p7s",
        "enclaves/talker/governance.p7s",
        "enclaves/talker/identity_ca.cert.pem",
        "enclaves/talker/permissions_ca.cert.pem",
    ):
        assert (keystore / f).is_file(), f  # fmt: skip
    out = subprocess.run(["openssl", "x509", "-in", str(keystore / "enclaves/talker/cert.pem"),
                          "-noout", "-subject"], capture_output=True, text=True)  # fmt: skip
    assert "CN = /talker" in out.stdout
    assert os.path.getsize(keystore / "enclaves/talker/permissions.p7s") > 500
