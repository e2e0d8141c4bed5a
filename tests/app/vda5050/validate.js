// Reads a JSON array of VDA 5050 order messages on stdin and writes, for each, whether the
// 2.0 order validator of vda-5050-lib (generated from the standard's JSON schema) accepts it
// and its errors: [{"valid": bool, "errors": [...]}, ...].
const { validateOrder } = require("vda-5050-lib/common/vda-5050-validators-2.0.js");

let input = "";
process.stdin.setEncoding("utf8");
process.stdin.on("data", (chunk) => { input += chunk; });
process.stdin.on("end", () => {
  const out = JSON.parse(input).map((order) => {
    const valid = validateOrder(order);
    return { valid, errors: valid ? [] : validateOrder.errors };
  });
  process.stdout.write(JSON.stringify(out));
});
