# For a PostgreSQL not run by CloudNativePG (a managed service): the URL the
# replicas connect with, in the Secret and key the Deployment reads. Create it
# with kubectl, never by committing a real password:
#
#   kubectl -n pointmark create secret generic pointmark-db-app \
#     --from-literal=uri='postgresql://pointmark:PASSWORD@db.example.com:5432/pointmark?sslmode=verify-full'
#
# The database must be UTF8 (createdb -E UTF8); the user needs CREATE on it
# for the first start's migrations.
apiVersion: v1
kind: Secret
metadata:
  name: pointmark-db-app
  namespace: pointmark
type: Opaque
stringData:
  uri: "postgresql://pointmark:REPLACE-ME@db.example.com:5432/pointmark?sslmode=verify-full"
