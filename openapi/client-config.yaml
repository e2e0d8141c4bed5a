# openapi-python-client configuration for the generated Python client (tests/app/test_client.py
# generates it from openapi/openapi.json into a temporary folder; nothing generated is committed).
project_name_override: srm-trajectory-client
package_name_override: srm_trajectory_client
# no formatter hooks: the generated code is used as is
post_hooks: []
