#!/usr/bin/env bash
# Makes a TEST public-key infrastructure for DDS Security (OMG DDS-Security 1.1, builtin plugins
# DDS:Auth:PKI-DH and DDS:Access:Permissions, section 9.3 and 9.4) with openssl:
#   ca_cert.pem / ca_key.pem            one CA that signs identities and the policy documents
#   <name>_cert.pem / <name>_key.pem    one identity per daemon or tool (EC P-256, ECDSA-SHA256)
#   governance.xml -> governance.p7s    domain rules: no unauthenticated participants, join access
#                                       control, discovery/liveliness/data encrypted, read and write
#                                       access control on every aosat_* topic
#   permissions.xml -> permissions.p7s  one grant per identity: publish and subscribe aosat_* in
#                                       the domain range, everything else denied
# The .p7s files are S/MIME signed by the CA, as the Permissions plugin requires (9.4.1.3).
# Usage: make_test_pki.sh OUT_DIR [DOMAIN_MIN DOMAIN_MAX] [NAME...]
#   default domains 0..230 (Cyclone's largest domain id is 230), default names: ingestd archiverd checker consoled
# Test material only: keys are unencrypted and the CA lives next to them.
set -euo pipefail
out="${1:?usage: make_test_pki.sh OUT_DIR [DOMAIN_MIN DOMAIN_MAX] [NAME...]}"
shift
dmin=0
dmax=230
if [ $# -ge 2 ] && [[ "$1" =~ ^[0-9]+$ ]] && [[ "$2" =~ ^[0-9]+$ ]]; then
  dmin="$1"
  dmax="$2"
  shift 2
fi
names=("$@")
if [ "${#names[@]}" -eq 0 ]; then names=(ingestd archiverd checker consoled); fi
command -v openssl > /dev/null || { echo "make_test_pki.sh: openssl not found (deploy/install_deps.sh)" >&2; exit 1; }
mkdir -p "$out"
cd "$out"
org="AOSAT Ground Segment Test"
now="$(date -u +%Y-%m-%dT%H:%M:%S)"
until="$(date -u -d '+10 years' +%Y-%m-%dT%H:%M:%S)"

openssl ecparam -name prime256v1 -genkey -noout -out ca_key.pem 2> /dev/null
openssl req -x509 -new -key ca_key.pem -sha256 -days 3650 -out ca_cert.pem \
  -subj "/C=US/O=${org}/CN=AOSAT Test CA" 2> /dev/null

for n in "${names[@]}"; do
  openssl ecparam -name prime256v1 -genkey -noout -out "${n}_key.pem" 2> /dev/null
  openssl req -new -key "${n}_key.pem" -out "${n}.csr" -subj "/C=US/O=${org}/CN=${n}" 2> /dev/null
  openssl x509 -req -in "${n}.csr" -CA ca_cert.pem -CAkey ca_key.pem -CAcreateserial -sha256 \
    -days 3650 -out "${n}_cert.pem" 2> /dev/null
  rm -f "${n}.csr"
done

cat > governance.xml <<GOV
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>${dmin}</min><max>${dmax}</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
GOV

{
  echo '<?xml version="1.0" encoding="UTF-8"?>'
  echo '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"'
  echo '     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">'
  echo '  <permissions>'
  for n in "${names[@]}"; do
    cat <<GRANT
    <grant name="${n}">
      <subject_name>CN=${n},O=${org},C=US</subject_name>
      <validity><not_before>${now}</not_before><not_after>${until}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>${dmin}</min><max>${dmax}</max></id_range></domains>
        <publish><topics><topic>aosat_*</topic></topics></publish>
        <subscribe><topics><topic>aosat_*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
GRANT
  done
  echo '  </permissions>'
  echo '</dds>'
} > permissions.xml

openssl smime -sign -in governance.xml -text -out governance.p7s -signer ca_cert.pem \
  -inkey ca_key.pem
openssl smime -sign -in permissions.xml -text -out permissions.p7s -signer ca_cert.pem \
  -inkey ca_key.pem
echo "make_test_pki.sh: CA, identities (${names[*]}), governance.p7s, permissions.p7s in $(pwd)"
